"""Issue 10, group 6 edges at the CLI: one line on stderr, exit 2, nothing printed before it.

Run as subprocesses: Python warnings (numpy overflow) then reach stderr as they would for a user
(in-process, pytest would capture them)."""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import MEMS_FILE


def higs(*args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "higs_cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


def one_line_exit_2(r: subprocess.CompletedProcess) -> str:
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("higs: "), r.stderr
    assert r.stdout == "", r.stdout  # refused before any table was printed
    return lines[0]


def test_df_frequency_whose_2_pi_f_overflows(tmp_path):
    line = one_line_exit_2(higs("df", "--k-h", "0.5", "--omega-h", "600", "--freq-hz", "1e308", cwd=tmp_path))
    assert "--freq-hz" in line


def test_df_outputs_that_are_folders_are_refused_before_computing(tmp_path):
    for opt in ("--plot", "--json"):
        line = one_line_exit_2(higs("df", "--k-h", "0.5", "--omega-h", "600", "--freq-hz", "10", opt, tmp_path,
                                    cwd=tmp_path))
        assert "folder" in line and opt in line
    assert list(tmp_path.iterdir()) == []


def test_df_huge_frequency_in_rad_s_prints_no_overflow_warning(tmp_path):
    r = higs("df", "--k-h", "0.5", "--omega-h", "600", "--freq-rad-s", "1e308", cwd=tmp_path)
    assert r.returncode == 0 and r.stderr == "", r.stderr
    assert "-38.146" in r.stdout  # the Clegg-limit phase, atan(pi/4) below zero: the large-t limit


def test_continuous_engine_with_an_absurd_gain_is_one_line(tmp_path):
    ctrl = tmp_path / "k.yaml"
    ctrl.write_text("controller: {type: multi_higs, k_h: [1e300, 1e300], omega_h: [11516, 11560]}\n")
    r = higs("simulate", MEMS_FILE, "--controller", ctrl, "--engine", "continuous", "--duration", "0.01", cwd=tmp_path)
    line = one_line_exit_2(r)
    assert "controller.k_h" in line and "Warning" not in r.stderr
