"""`higs df` and `higs freq` from the shell: outputs, reports and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from higs_cli.freq import element as E
from tests.conftest import PLANTS

ROOT = Path(__file__).resolve().parents[2]


def higs(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "higs_cli", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)


def test_df_json_and_plot(tmp_path):
    out = higs("df", "--k-h", "0.5617", "--omega-h", "11516", "--freq-hz", "100,3665,1e4",
               "--harmonics", "1,3,5", "--sample-rate-hz", "80000", "--json", str(tmp_path / "df.json"),
               "--plot", str(tmp_path / "df.png"))
    assert out.returncode == 0, out.stderr
    d = json.loads((tmp_path / "df.json").read_text())
    w = 2 * np.pi * np.array([100.0, 3665.0, 1e4])
    assert np.allclose(d["frequency_rad_s"], w)
    D = E.describing_function_complex_form(0.5617, 11516.0, w)
    assert np.allclose(d["re"], D.real, rtol=1e-12) and np.allclose(d["im"], D.imag, rtol=1e-12)
    assert set(d["harmonics"]) == {"3", "5"}
    assert np.allclose(d["harmonics"]["3"]["re"], E.hosidf(0.5617, 11516.0, w, 3).real, rtol=1e-12)
    assert d["sampled"]["sample_rate_hz"] == 80000
    assert (tmp_path / "df.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "3665" in out.stdout


@pytest.mark.parametrize("args,needle", [
    (["--omega-h", "1", "--freq-hz", "1"], "--k-h"),
    (["--k-h", "abc", "--omega-h", "1", "--freq-hz", "1"], "--k-h"),
    (["--k-h", "-1", "--omega-h", "1", "--freq-hz", "1"], "--k-h"),
    (["--k-h", "1", "--omega-h", "nan", "--freq-hz", "1"], "--omega-h"),
    (["--k-h", "1", "--omega-h", "1"], "--freq-hz"),
    (["--k-h", "1", "--omega-h", "1", "--freq-hz", "1", "--freq-rad-s", "1"], "--freq-hz"),
    (["--k-h", "1", "--omega-h", "1", "--freq-hz", "1,,2"], "--freq-hz"),
    (["--k-h", "1", "--omega-h", "1", "--freq-hz", "0"], "--freq-hz"),
    (["--k-h", "1", "--omega-h", "1", "--freq-hz", "1", "--harmonics", "1,x"], "--harmonics"),
    (["--k-h", "1", "--omega-h", "1", "--freq-hz", "500", "--sample-rate-hz", "800"], "Nyquist"),
    (["--k-h", "1", "--omega-h", "1", "--freq-hz", "1", "--bogus"], "--bogus"),
    (["--k-h", "1", "--omega-h", "1", "--freq-hz", "1", "extra"], "extra"),
])
def test_df_bad_inputs_are_one_line_errors(args, needle):
    out = higs("df", *args)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in out.stderr


def test_freq_mems_report(tmp_path):
    rep = tmp_path / "rep"
    out = higs("freq", "mems_2dof", "--controller", "mems_2dof_paper",
               "--report", str(rep), "--json", str(tmp_path / "f.json"))
    assert out.returncode == 0, out.stderr
    for name in ("bode.png", "bode_x.png", "bode_y.png", "bode_offdiag.png", "eigenloci.png", "report.md", "report.html"):
        assert (rep / name).exists(), name
    html = (rep / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 5 and "<img" in html
    d = json.loads((tmp_path / "f.json").read_text())
    peaks = d["responses"][0]["peaks"]
    assert [p["channel"] for p in peaks] == ["x", "y"]
    assert all(p["reduction_db"] > 10 for p in peaks)
    md = (rep / "report.md").read_text()
    assert f"{peaks[0]['reduction_db']:.2f} dB" in md and "not a stability" in md


def test_freq_frd_only_plant_and_errors(tmp_path):
    from higs_cli.io.files import load_plant
    from higs_cli.lti import freqresp

    ss = load_plant(PLANTS / "mems_2dof.yaml").ss
    f = np.logspace(2, np.log10(25000), 1500)
    G = freqresp(ss, 2 * np.pi * f)
    cols = ["frequency"] + [f"G{i}{j}_{p}" for i in (1, 2) for j in (1, 2) for p in ("re", "im")]
    data = [f] + [getattr(G[:, i, j], p) for i in (0, 1) for j in (0, 1) for p in ("real", "imag")]
    np.savetxt(tmp_path / "d.csv", np.column_stack(data), delimiter=",", header=",".join(cols), comments="")
    (tmp_path / "p.yaml").write_text("name: frd2\nfrd:\n  file: d.csv\n")
    out = higs("freq", str(tmp_path / "p.yaml"), "--controller", "mems_2dof_paper",
               "--report", str(tmp_path / "r"))
    assert out.returncode == 0, out.stderr
    assert "frd" in out.stdout and (tmp_path / "r" / "bode.png").exists()
    # --sampled without any sample rate, a controller that does not fit, a bad engine, a bad option
    (tmp_path / "c.yaml").write_text("controller: {type: multi_higs, k_h: [0.5, 0.5], omega_h: [100, 100]}\n")
    (tmp_path / "c3.yaml").write_text("controller: {type: multi_higs, k_h: [0.5, 0.5, 0.5], omega_h: [1, 1, 1]}\n")
    for args, needle in ((["--controller", str(tmp_path / "c.yaml"), "--sampled"], "sample_rate_hz"),
                         (["--controller", str(tmp_path / "c3.yaml")], "k_h"),
                         (["--controller", str(tmp_path / "c.yaml"), "--engine", "sampled"], "--engine"),
                         (["--controller", str(tmp_path / "c.yaml"), "--points", "x"], "--points")):
        bad = higs("freq", str(tmp_path / "p.yaml"), *args)
        lines = bad.stderr.strip().splitlines()
        assert bad.returncode == 2 and len(lines) == 1 and needle in lines[0], bad.stderr


def test_freq_exit_1_when_eigenloci_come_close_to_1(tmp_path):
    wn = 2 * np.pi * 1000
    (tmp_path / "p.yaml").write_text(
        "name: mode\nstate_space:\n"
        f"  A: [[0, 1], [{-wn ** 2!r}, {-0.02 * wn!r}]]\n  B: [[0], [{wn ** 2!r}]]\n  C: [[1, 0]]\n")
    (tmp_path / "c.yaml").write_text("controller: {type: higs, k_h: 0.95, omega_h: 10000}\n")
    out = higs("freq", str(tmp_path / "p.yaml"), "--controller", str(tmp_path / "c.yaml"), "--points", "200")
    assert out.returncode == 1, out.stderr
    assert "NOT clear" in out.stdout
