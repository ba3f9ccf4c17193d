"""`higs simulate`: malformed controller files and scenario options give one-line errors (exit 2),
divergence exits 1 without writing, and --out/--json write what the issue lists."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from higs_cli.cli.app import app
from tests.conftest import CONFIGS, PLANTS

ROOT = Path(__file__).resolve().parents[2]
MEMS = str(PLANTS / "mems_2dof.yaml")
PAPER = str(CONFIGS / "mems_2dof_paper.yaml")


def invoke(args):
    return CliRunner().invoke(app, ["simulate", *args])


def one_line_error(res, code=2):
    text = (res.stderr if hasattr(res, "stderr") else "") or res.output
    assert res.exit_code == code, (res.exit_code, res.output)
    assert "Traceback" not in text
    assert res.exception is None or isinstance(res.exception, SystemExit)
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, text
    return lines[0]


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


CTRL_CASES = {
    "no_controller_block": ("name: x\n", "controller"),
    "bad_type": ("controller: {type: multi_hig, k_h: [0.5, 0.6], omega_h: [1, 2]}\n", "did you mean 'multi_higs'"),
    "missing_k_h": ("controller: {type: multi_higs, omega_h: [1, 2]}\n", "controller.k_h"),
    "negative_gain": ("controller: {type: multi_higs, k_h: [-0.5, 0.6], omega_h: [1, 2]}\n", "controller.k_h[0]"),
    "text_gain": ("controller: {type: multi_higs, k_h: [abc, 0.6], omega_h: [1, 2]}\n", "controller.k_h[0]"),
    "wrong_channel_count": ("controller: {type: multi_higs, k_h: [0.5, 0.6, 0.7], omega_h: [1, 2, 3]}\n",
                            "expected 2 gains"),
    "length_mismatch": ("controller: {type: multi_higs, k_h: [0.5, 0.6], omega_h: [1]}\n", "controller.omega_h"),
    "siso_on_mimo": ("controller: {type: higs, k_h: [0.5], omega_h: [1]}\n", "multi_higs"),
    "cascade_violation": ("controller: {type: cascade_higs, k_h: [0.5, 1.0], omega_h: [100, 10]}\n",
                          "k2*omega1 <= k1*omega2"),
    "bad_delay": ("controller: {type: multi_higs, k_h: [0.5, 0.6], omega_h: [1, 2]}\n"
                  "implementation: {delay_samples: 1.5}\n", "implementation.delay_samples"),
    "unknown_key": ("controller: {type: multi_higs, k_h: [0.5, 0.6], omega_h: [1, 2], gain: 3}\n", "gain"),
    "not_yaml": ("controller: [unclosed\n", ""),
}


@pytest.mark.parametrize("case", sorted(CTRL_CASES))
def test_malformed_controller_files(tmp_path, case):
    text, needle = CTRL_CASES[case]
    path = write(tmp_path, f"{case}.yaml", text)
    line = one_line_error(invoke([MEMS, "--controller", path]))
    assert path in line and needle in line


OPTION_CASES = {
    "unknown_scenario": (["--scenario", "ramp"], "--scenario"),
    "duty_out_of_range": (["--duty", "1.5"], "--duty"),
    "duty_not_number": (["--duty", "half"], "--duty"),
    "negative_duration": (["--duration", "-1"], "--duration"),
    "nan_amplitude": (["--amplitude", "nan"], "--amplitude"),
    "zero_frequency": (["--frequency-hz", "0"], "--frequency-hz"),
    "x0_wrong_scenario": (["--x0", "1,2,3,4"], "--x0"),
    "x0_wrong_count": (["--scenario", "initial", "--x0", "1,2"], "expected 4 numbers"),
    "initial_without_x0": (["--scenario", "initial"], "--x0"),
    "file_without_csv": (["--scenario", "file"], "--input-file"),
    "channel_out_of_range": (["--channels", "3"], "--channels"),
    "channel_zero_based": (["--channels", "0"], "--channels"),
    "bad_engine": (["--engine", "rk4"], "--engine"),
    "bad_format": (["--format", "xlsx"], "--format"),
    "unknown_option": (["--speed", "3"], "--speed"),
    "f1_on_pulse": (["--f1-hz", "100"], "--f1-hz"),
    "too_long": (["--duration", "1e4"], "--duration"),
    "bad_sample_rate": (["--sample-rate-hz", "-5"], "--sample-rate-hz"),
    "bad_delay": (["--delay-samples", "0.5"], "--delay-samples"),
}


@pytest.mark.parametrize("case", sorted(OPTION_CASES))
def test_bad_scenario_options(case):
    extra, needle = OPTION_CASES[case]
    line = one_line_error(invoke([MEMS, "--controller", PAPER, *extra]))
    assert needle in line


CSV_CASES = {
    "no_header": ("0,1\n1,2\n", "header"),
    "wrong_columns": ("t,w1,w2,w3\n0,1,2,3\n1,1,2,3\n", "expected 1 or 2 input columns"),
    "not_a_number": ("t,w1\n0,1\n0.1,abc\n", "row 3"),
    "decreasing_time": ("t,w1\n0,1\n0.2,1\n0.1,1\n", "strictly increasing"),
    "ragged_row": ("t,w1,w2\n0,1,2\n0.1,1\n", "row 3"),
    "one_row": ("t,w1\n0,1\n", "at least 2"),
    "inf_value": ("t,w1\n0,1\n0.1,inf\n", "finite"),
    "starts_late": ("t,w1\n0.5,1\n1,1\n", "<= 0"),
}


@pytest.mark.parametrize("case", sorted(CSV_CASES))
def test_bad_input_csv(tmp_path, case):
    text, needle = CSV_CASES[case]
    path = write(tmp_path, "w.csv", text)
    line = one_line_error(invoke([MEMS, "--controller", PAPER, "--scenario", "file", "--input-file", path]))
    assert path in line and needle in line


def test_missing_input_csv(tmp_path):
    line = one_line_error(invoke([MEMS, "--controller", PAPER, "--scenario", "file", "--input-file",
                                  str(tmp_path / "nope.csv")]))
    assert "file not found" in line


def test_out_and_json(tmp_path):
    out = tmp_path / "run"
    js = tmp_path / "m.json"
    res = invoke([MEMS, "--controller", PAPER, "--duration", "0.1", "--out", str(out), "--json", str(js)])
    assert res.exit_code == 0, res.output
    # issue 14: report.md + report.html like every command's report folder (--out is --report's old name)
    assert {p.name for p in out.iterdir()} == {"timeseries.csv", "metrics.json", "response.png", "report.md",
                                               "report.html"}
    d = json.loads(js.read_text())
    assert d == json.loads((out / "metrics.json").read_text())
    for key in ("metrics", "invariants", "engine", "sample_rate_hz", "steps"):
        assert key in d
    assert {"sector_max_violation", "dissipation_max_violation"} <= set(d["invariants"])
    m = d["metrics"]["closed_loop"][0]
    assert set(m) >= {"output", "peak", "overshoot_pct", "settling_time_s", "rise_time_s", "iae", "final_value"}
    data = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    assert data.size == d["steps"] == 8001
    assert np.all(np.isfinite(data.view((float, len(data.dtype.names)))))
    # the file matches the JSON: the closed-loop peak of output x
    assert np.max(np.abs(data["y_closed_x"])) == pytest.approx(m["peak"], rel=1e-9)


def test_npz_and_file_scenario(tmp_path):
    t = np.linspace(0, 0.02, 201)
    w = 0.05 * (t > 0.005)
    csv = tmp_path / "w.csv"
    csv.write_text("t,w1\n" + "\n".join(f"{a:.6g},{b:.6g}" for a, b in zip(t, w)) + "\n")
    out = tmp_path / "run"
    res = invoke([MEMS, "--controller", PAPER, "--scenario", "file", "--input-file", str(csv), "--out", str(out),
                  "--format", "npz"])
    assert res.exit_code == 0, res.output
    z = np.load(out / "timeseries.npz")
    assert z["t"][-1] == pytest.approx(0.02)
    np.testing.assert_allclose(z["w_x"], np.interp(z["t"], t, w), atol=1e-12)
    np.testing.assert_array_equal(z["w_x"], z["w_y"])     # one column drives every input


def test_divergence_exits_1_and_writes_nothing(tmp_path):
    plant = write(tmp_path, "lag.yaml", "name: lag\nstate_space:\n  A: [[-50.0]]\n  B: [[50.0]]\n  C: [[1.0]]\n"
                  "implementation:\n  sample_rate_hz: 2000\n")
    ctrl = write(tmp_path, "big.yaml", "controller: {type: higs, k_h: [40], omega_h: [10000]}\n")
    out = tmp_path / "run"
    res = invoke([plant, "--controller", ctrl, "--scenario", "step", "--duration", "2", "--out", str(out)])
    line = one_line_error(res, code=1)
    assert "diverged" in line
    assert not out.exists()
