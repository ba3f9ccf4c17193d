"""Issue 14: one grammar, one error style, tables that keep every digit, plots that show what
their titles state, numbers to their meaningful digits. Each test pins one finding."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from higs_cli.cli.app import app
from tests.conftest import CONFIGS, PLANTS

ROOT = Path(__file__).resolve().parents[1]
MEMS = str(PLANTS / "mems_2dof.yaml")
PAPER = str(CONFIGS / "mems_2dof_paper.yaml")

# a light 1-mode collocated plant (omega_n = 2 pi 200 Hz, zeta = 0.02): fast runs
WN = 2 * np.pi * 200.0
ONE_MODE = ("name: one_mode\nstate_space:\n"
            f"  A: [[0, 1], [{-WN ** 2!r}, {-0.04 * WN!r}]]\n  B: [[0], [{WN ** 2!r}]]\n  C: [[1, 0]]\n"
            "implementation: {sample_rate_hz: 20000}\n")
ONE_CTRL = "controller: {type: higs, k_h: 0.5, omega_h: 600}\n"


def higs(*args: str) -> subprocess.CompletedProcess:
    """The installed command in a subprocess, stdout a pipe (not a terminal), as `| cat` sees it."""
    return subprocess.run([sys.executable, "-m", "higs_cli", *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=600)


def one_line(text: str) -> str:
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, text
    assert "Traceback" not in text
    return lines[0]


@pytest.fixture()
def one_mode(tmp_path):
    (tmp_path / "p.yaml").write_text(ONE_MODE)
    (tmp_path / "c.yaml").write_text(ONE_CTRL)
    return tmp_path / "p.yaml", tmp_path / "c.yaml"


# ---------------------------------------------------------------- 7: one error style
@pytest.mark.parametrize("args,hint", [
    (["certify", "--contoller", "x", "mems_2dof"], "did you mean --controller"),
    (["design", "mems_2dof", "--pulse-hzz", "3"], "did you mean --pulse-hz"),
    (["batch", "x", "--jbos", "2"], "did you mean --jobs"),
    (["simulate", "mems_2dof", "--controler", "x"], "did you mean --controller"),
    (["freq", "mems_2dof", "--contrller", "x"], "did you mean --controller"),
    (["certfy", "mems_2dof"], "did you mean certify"),
    (["certify"], "missing PLANT"),
])
def test_usage_errors_are_one_line_with_a_hint(args, hint):
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 2, res.output
    line = one_line(res.output)
    assert line.startswith("higs: ") and hint in line, line


def test_controller_given_as_plant_gets_a_hint(tmp_path):
    res = CliRunner().invoke(app, ["certify", PAPER])
    assert res.exit_code == 2
    line = one_line(res.output)
    assert "looks like a controller file" in line and "--controller" in line


def test_plant_given_as_controller_gets_a_hint():
    res = CliRunner().invoke(app, ["simulate", MEMS, "--controller", MEMS])
    assert res.exit_code == 2 and "looks like a plant file" in one_line(res.output)


# ---------------------------------------------------------------- 8: completion
def test_shell_completion_is_available():
    res = CliRunner().invoke(app, ["--help"])
    assert "--install-completion" in res.output
    # the shell is named explicitly: typer otherwise detects it from the parent processes, and a
    # test run started by a non-shell (a scheduler, a service) has none to detect
    env = {**os.environ, "_TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION": "1"}
    out = subprocess.run([sys.executable, "-m", "higs_cli", "--show-completion", "bash"], capture_output=True,
                         text=True, cwd=ROOT, timeout=600, env=env)
    assert out.returncode == 0 and "complete_bash" in out.stdout and "COMPREPLY" in out.stdout, out.stderr


# ---------------------------------------------------------------- 6: one vocabulary
def _options(name: str) -> dict[str, bool]:
    import typer.main

    cmd = typer.main.get_command(app).commands[name]
    out = {}
    for p in cmd.params:
        for o in getattr(p, "opts", []) + getattr(p, "secondary_opts", []):
            out[o] = bool(getattr(p, "hidden", False))
    return out


def test_one_option_vocabulary():
    for name in ("certify", "design", "simulate", "freq"):
        opts = _options(name)
        assert opts.get("--report") is False, name          # every report folder is --report DIR
        assert opts.get("--json") is False, name
        assert opts.get("-q") is False and opts.get("--quiet") is False, name
    assert _options("batch").get("-q") is False and _options("batch").get("--jobs") is False
    assert _options("simulate").get("--pulse-hz") is False and _options("design").get("--pulse-hz") is False
    assert _options("simulate")["--out"] is True and _options("simulate")["--frequency-hz"] is True  # hidden aliases
    assert _options("freq").get("--engine") is False and _options("freq")["--sampled"] is True
    assert _options("simulate").get("--engine") is False and _options("certify").get("--engine") is False


def test_simulate_options_are_typed():
    res = CliRunner().invoke(app, ["simulate", MEMS, "--controller", PAPER, "--duration", "abc"])
    assert res.exit_code == 2 and "--duration" in one_line(res.output)
    help_text = CliRunner().invoke(app, ["simulate", "--help"]).output
    assert "<str>" not in help_text and "TEXT" not in help_text.split("--duration")[1].split("\n")[0]


# ---------------------------------------------------------------- --json - on stdout
def test_json_dash_prints_json_on_stdout():
    out = higs("certify", MEMS, "--json", "-")
    assert out.returncode in (0, 1), out.stderr
    data = json.loads(out.stdout)                       # stdout is the JSON and nothing else
    assert data["plant"] == "mems_2dof" and not (ROOT / "-").exists()
    assert "verdict:" in out.stderr                     # the human output moved to stderr


# ---------------------------------------------------------------- 5, 10, 11, 2: simulate end to end
def test_piped_simulate_keeps_every_metric_digit(tmp_path, one_mode):
    from higs_cli.numbers import num, vs_scale

    plant, ctrl = one_mode
    js = tmp_path / "m.json"
    out = higs("simulate", str(plant), "--controller", str(ctrl), "--json", str(js), "--report", str(tmp_path / "r"))
    assert out.returncode == 0, out.stderr
    data = json.loads(js.read_text())
    assert "..." not in out.stdout and "…" not in out.stdout
    for loop in ("open_loop", "closed_loop"):
        for m in data["metrics"][loop]:
            peak = max(x["peak"] for x in (data["metrics"]["open_loop"][0], data["metrics"]["closed_loop"][0]))
            expected = [num(m["peak"]), num(m["iae"]), num(m["settling_time_s"] * 1e3, 4),
                        vs_scale(m["final_value"], peak)]
            for text in expected:                      # the table's numbers are the JSON's, uncut
                assert text in out.stdout, (text, out.stdout)
    for name in ("report.html", "report.md", "response.png", "timeseries.csv", "metrics.json"):
        assert (tmp_path / "r" / name).stat().st_size > 0, name


def test_simulate_repeats_the_design_scenario(tmp_path, one_mode):
    plant, _ = one_mode
    ctrl = tmp_path / "designed.yaml"
    ctrl.write_text(ONE_CTRL + "design: {scenario: {kind: pulse, duration_s: 0.5, amplitude: 0.2, start_s: 0.0, "
                               "frequency_hz: 4.0, duty: 0.5}}\n")
    js = tmp_path / "m.json"
    res = CliRunner().invoke(app, ["simulate", str(plant), "--controller", str(ctrl), "--json", str(js), "-q"])
    assert res.exit_code == 0, res.output
    sc = json.loads(js.read_text())["scenario"]
    assert sc["frequency_hz"] == 4.0 and sc["duration_s"] == 0.5 and sc["amplitude"] == 0.2
    res = CliRunner().invoke(app, ["simulate", str(plant), "--controller", str(ctrl), "--json", str(js), "-q",
                                   "--pulse-hz", "8"])
    assert json.loads(js.read_text())["scenario"]["frequency_hz"] == 8.0   # an option still wins


# ---------------------------------------------------------------- 1: the zoom shows the worst edge
def test_zoom_panel_shows_the_worst_edge(one_mode):
    """Independent: settle each edge by hand from the time series; the zoom must be on a worst one."""
    from higs_cli.io.files import load_controller, load_plant
    from higs_cli.report.sim_report import zoom_window
    from higs_cli.sim.engine import simulate
    from higs_cli.sim.scenarios import Scenario

    plant, ctrl = load_plant(one_mode[0]), load_controller(one_mode[1])
    # unequal edges: a duty of 0.3 leaves the falling edges more time than the rising ones
    res = simulate(plant, ctrl, Scenario(kind="pulse", duration_s=0.3, amplitude=0.1, frequency_hz=10.0, duty=0.3))
    cl = res.closed_loop
    t, y, w = cl.t, cl.y[:, 0], cl.w[:, 0]
    T = t[1] - t[0]
    starts = [0] + list(np.flatnonzero(np.diff(w) != 0) + 1)
    bounds = starts + [t.size]
    settle = {}
    prev = 0.0
    for a, b in zip(bounds[:-1], bounds[1:]):
        level = y[b - 1]                                   # where this segment ends up
        out = np.flatnonzero(np.abs(y[a:b] - level) > 0.02 * abs(level - prev))
        settle[float(t[a])] = (out[-1] + 1) * T if out.size else 0.0
        prev = level
    worst = max(settle.values())
    z0, z1, edge = zoom_window(res, 0)
    m = res.metrics["closed_loop"][0]
    assert edge == pytest.approx(m.worst_edge_s) and z0 < edge < z1
    at_edge = min(settle.items(), key=lambda kv: abs(kv[0] - edge))[1]
    assert at_edge >= worst - 3 * T, (edge, settle)        # the panel shows a worst edge
    assert z1 >= edge + min(at_edge, 0.05)                   # ... and long enough to see it settle


# ---------------------------------------------------------------- 10: numbers
def test_numbers_to_meaningful_digits():
    from higs_cli.numbers import num, plural, vector, vs_scale

    assert num(4.94e-324) == "0" and vs_scale(5.231e-61, 0.2) == "0"
    assert vs_scale(5.231e-61, 0.2, show_level=True).startswith("0 (round-off")
    assert vs_scale(1.6e-7, 0.2) == "1.6e-07"              # a real residual stays
    assert vector(np.array([5e-05])) == "[5e-05]"
    assert num(4.6337890625, 3) == "4.63" and num(80000.0) == "80000" and num(11516.3) == "11516"
    assert plural(1, "error") == "1 error" and plural(2, "error") == "2 errors"


def test_plain_tables_never_cut_digits():
    from io import StringIO

    from rich.console import Console
    from rich.table import Table

    from higs_cli.cli.tables import print_table

    t = Table(title="t")
    for c in ("a", "b \\[ms]", "c"):
        t.add_column(c, justify="right")
    vals = ["119.2345678901", "-7.49123456e-05", "x" * 60]
    t.add_row(*vals)
    buf = StringIO()
    con = Console(file=buf, width=40, force_terminal=False)
    print_table(con, t)
    text = buf.getvalue()
    assert all(v in text for v in vals) and "b [ms]" in text and "…" not in text


def test_certify_details_have_no_numpy_array_repr():
    from higs_cli.io.files import load_plant
    from higs_cli.ni import certify

    res = certify(load_plant(MEMS))
    det = [c.detail for c in res.checks if c.name.startswith("CB + B^T")][0]
    assert "eig = [-4.40514, 1.01674]" in det and "e-" not in det.split("(")[0]


# ---------------------------------------------------------------- 4: narrow-ridge warning
def test_robustness_warning_factor():
    from higs_cli.synthesis.sweep import ROBUST_FACTOR, robustness_warning

    ok = {"0.05": {"runs": 8, "worst_score": 1.1, "rejected": 0, "parameter": "omega_h", "radius": 0.05},
          "k_h 0.1": {"runs": 8, "worst_score": 1.2, "rejected": 0, "parameter": "k_h", "radius": 0.1}}
    assert robustness_warning(1.0, ok, "settling") is None
    ridge = dict(ok, **{"0.05": {"runs": 8, "worst_score": 1.40, "rejected": 0, "parameter": "omega_h",
                                 "radius": 0.05}})
    msg = robustness_warning(1.0, ridge, "settling")
    assert msg and "+-5 % omega_h" in msg and "1.40x" in msg and f"{ROBUST_FACTOR:g}x" in msg
    rej = dict(ok, **{"k_h 0.1": {"runs": 8, "worst_score": 1.0, "rejected": 3, "parameter": "k_h", "radius": 0.1}})
    assert "3 of 8 runs rejected" in robustness_warning(1.0, rej, "settling")
    only_2pct = {"0.02": {"runs": 8, "worst_score": 9.0, "rejected": 0, "parameter": "omega_h", "radius": 0.02}}
    assert robustness_warning(1.0, only_2pct, "settling") is None   # the stated checks are +-5 % and +-10 %


# ---------------------------------------------------------------- 3: the trade-off in the design table
def test_design_rows_show_peak_and_dc_gain_rise(one_mode):
    from higs_cli.io.files import load_controller, load_plant
    from higs_cli.lti import dc_gain
    from higs_cli.sim.scenarios import Scenario
    from higs_cli.synthesis.compare import compare_designs

    plant, ctrl = load_plant(one_mode[0]), load_controller(one_mode[1])
    sc = Scenario(kind="pulse", duration_s=0.2, amplitude=0.1, frequency_hz=10.0)
    rows = compare_designs(plant, ctrl, sc, None).rows()
    g0 = float(dc_gain(plant.ss)[0, 0])
    closed = [r for r in rows if r["design"] == "designed"][0]
    # positive feedback in gain mode: DC gain g0 / (1 - k g0) (closed form)
    assert closed["dc_gain_ratio"] == pytest.approx(1 / (1 - 0.5 * g0), rel=1e-9)
    assert [r for r in rows if r["design"] == "open loop"][0]["dc_gain_ratio"] == 1.0
    assert closed["peak"] > 0


# ---------------------------------------------------------------- 11: batch skips what design cannot do
def test_batch_skips_a_plant_with_a_pole_at_the_origin(tmp_path):
    from dataclasses import replace

    from higs_cli.batch.steps import StepSkipped, step_design
    from higs_cli.errors import NegativeResult
    from higs_cli.io.files import load_plant

    plant = load_plant(PLANTS / "free_mass_flexible.yaml")
    with pytest.raises(StepSkipped, match="pole at s = 0"):
        step_design(plant, {})
    with pytest.raises(NegativeResult, match="pole at s = 0"):
        step_design(replace(plant, expect={**plant.expect, "design": "designed"}), {})


# ---------------------------------------------------------------- 9: freq and df defaults, chirp
def test_freq_without_controller_is_the_open_loop_view(tmp_path):
    res = CliRunner().invoke(app, ["freq", MEMS, "--report", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert "open loop" in res.output and "3660" in res.output        # the MEMS resonance, in Hz
    for name in ("bode.png", "report.md", "report.html"):
        assert (tmp_path / "r" / name).exists()


def test_df_plot_has_a_default_range(tmp_path):
    res = CliRunner().invoke(app, ["df", "--k-h", "0.5", "--omega-h", "1000", "--plot", str(tmp_path / "d.png")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "d.png").read_bytes()[:4] == b"\x89PNG"


def test_default_chirp_reaches_the_mems_resonance():
    from higs_cli.api import default_chirp_end_hz
    from higs_cli.io.files import load_plant

    A = load_plant(MEMS).ss.A
    top = float(np.abs(np.linalg.eigvals(A)).max() / (2 * np.pi))       # ~3.67 kHz
    f1 = default_chirp_end_hz(A, 80000.0, 10.0)
    assert f1 > top and f1 <= 20000.0


# ---------------------------------------------------------------- 10: eigenloci winding count
def test_winding_count_is_refined_or_unverified():
    import tempfile

    from higs_cli.controller import Controller
    from higs_cli.freq.loop import MAX_WINDING_STEP_DEG, controller_df, eigenloci_check
    from higs_cli.io.files import load_plant
    from higs_cli.lti import freqresp

    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "p.yaml").write_text(ONE_MODE)
        ss = load_plant(Path(d) / "p.yaml").ss
    ctrl = Controller(type="higs", k_h=(0.5,), omega_h=(600.0,))
    w = np.geomspace(2 * np.pi * 20, 2 * np.pi * 2000, 9)             # far too coarse at the resonance
    G, D = freqresp(ss, w), controller_df(ctrl, w)
    coarse = eigenloci_check(w, G, D, 0.1)
    assert coarse.max_phase_step_deg > MAX_WINDING_STEP_DEG
    assert not coarse.winding_verified and not coarse.passed          # not claimed clear of 1

    def ev(wv):
        return freqresp(ss, wv), controller_df(ctrl, wv)

    fine = eigenloci_check(w, G, D, 0.1, ev)
    assert fine.winding_verified and fine.max_phase_step_deg <= MAX_WINDING_STEP_DEG
    # second method: a dense grid gives the same count
    wd = np.geomspace(w[0], w[-1], 20000)
    dense = eigenloci_check(wd, freqresp(ss, wd), controller_df(ctrl, wd), 0.1)
    assert round(2 * fine.net_turns) == round(2 * dense.net_turns)
