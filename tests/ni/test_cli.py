"""`higs certify` end to end: exit codes, JSON fields, one-line input errors, the report."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def run(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "higs_cli", "certify", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


def test_mems_cli_json_and_report(tmp_path):
    out = tmp_path / "r.json"
    rep = tmp_path / "rep"
    p = run("mems_2dof", "--json", str(out), "--report", str(rep))
    assert p.returncode == 1, p.stderr
    assert "verdict: ni_within_precision" in p.stdout
    d = json.loads(out.read_text())
    assert d["verdict"] == "ni_within_precision" and d["plant"] == "mems_2dof" and d["shape"] == [2, 2]
    for key in ("checks", "violation_bands", "dc_gain", "certificate", "timings_s", "nearby"):
        assert key in d
    assert {"name", "passed", "value", "detail"} <= set(d["checks"][0])
    bands = d["violation_bands"]
    assert bands[0]["lo_rad_s"] == 0.0 and bands[1]["hi_rad_s"] is None
    assert {"lo_rad_s", "hi_rad_s", "worst", "at_rad_s", "cause"} <= set(bands[0])
    html = (rep / "report.html").read_text()
    assert "data:image/png;base64," in html and "ni_within_precision" in html
    assert (rep / "report.md").exists() and (rep / "ni_eigenvalues.png").stat().st_size > 1000
    assert (rep / "singular_values.png").stat().st_size > 1000


def test_strictly_ni_plant_exit_0(tmp_path):
    f = tmp_path / "ok.yaml"
    f.write_text("name: ok\nstate_space:\n  A: [[0, 1], [-100, -2]]\n  B: [[0], [1]]\n  C: [[1, 0]]\n")
    p = run(str(f))
    assert p.returncode == 0, p.stdout + p.stderr
    assert "verdict: strictly_ni" in p.stdout


def test_non_square_exit_2_one_line(tmp_path):
    f = tmp_path / "ns.yaml"
    f.write_text("name: ns\nstate_space:\n  A: [[0, 1], [-100, -2]]\n  B: [[0, 1], [1, 0]]\n  C: [[1, 0]]\n")
    p = run(str(f))
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "NI needs a square plant" in lines[0]
    assert "ns.yaml" in lines[0] and "state_space.B/C" in lines[0]
    assert "Traceback" not in p.stderr
