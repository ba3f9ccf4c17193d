"""Issue 10, budgets: every refusal through the CLI is one stderr line naming the option, exit 2,
and nothing written; the largest accepted value it states is accepted, just past it is refused."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from higs_cli.data import configs_dir, plants_dir
from higs_cli.errors import ArgumentError
from higs_cli.io import budget
from higs_cli.synthesis import budget as design_budget
from tests.conftest import MEMS_FILE  # noqa: E402  (the installed package's bundled plant)

CTRL = configs_dir() / "mems_2dof_paper.yaml"
RATE = 80000.0          # implementation.sample_rate_hz of the paper's controller file (and of the MEMS plant)
MEMS_STATES, MEMS_IO = 4, 2


def higs(*args, cwd):
    return subprocess.run([sys.executable, "-m", "higs_cli", *args], capture_output=True, text=True, cwd=cwd, timeout=600)


def refused(r, option: str) -> str:
    """The one stderr line of a clean refusal (exit 2) that names ``option``."""
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1, r.stderr
    assert option in lines[0], lines[0]
    return lines[0]


def largest_value(line: str) -> float:
    m = re.search(r"largest accepted value is ([0-9.e+-]+) s", line)
    assert m, line
    return float(m.group(1))


def nothing_written(folder) -> None:
    assert sorted(p.name for p in folder.iterdir()) == []


def test_continuous_engine_past_its_sample_cap_is_refused_at_once(tmp_path):
    r = higs("simulate", str(MEMS_FILE), "--controller", str(CTRL), "--engine", "continuous", "--duration", "1.3",
             "--out", "out", "--json", "r.json", cwd=tmp_path)
    line = refused(r, "--duration")
    # closed form: the cap in output samples over the output rate (the controller's 80 kHz grid)
    assert largest_value(line) == pytest.approx(budget.MAX_CONTINUOUS_SAMPLES / RATE, rel=1e-12)
    nothing_written(tmp_path)


def test_discrete_simulation_past_its_measured_memory_is_refused(tmp_path):
    r = higs("simulate", str(MEMS_FILE), "--controller", str(CTRL), "--duration", "100", "--out", "out",
             "--json", "r.json", cwd=tmp_path)
    line = refused(r, "--duration")
    per = float(re.search(r"measured ([0-9.]+) bytes per sample", line).group(1))
    # physics lower bound: open and closed loop each keep x, y and u (float64) for every sample
    assert per >= 2 * 8 * (MEMS_STATES + 2 * MEMS_IO)
    most = largest_value(line)
    assert 0 < most < 100 and most * RATE * (per - 0.5) <= budget.MAX_BYTES  # per is printed rounded
    nothing_written(tmp_path)


def test_design_past_its_sweep_work_is_refused(tmp_path):
    r = higs("design", str(MEMS_FILE), "--duration", "100", "-o", "c.yaml", "--json", "d.json", "-q", cwd=tmp_path)
    line = refused(r, "--duration")
    runs = int(re.search(r"up to (\d+) runs", line).group(1))
    # the work limit in closed form: runs x samples per run (a 4-state plant has weight 1)
    most = largest_value(line)
    assert most * RATE * runs <= design_budget.MAX_SWEEP_WORK < 1.01 * most * RATE * runs
    nothing_written(tmp_path)


def test_design_past_its_measured_memory_is_refused(tmp_path):
    r = higs("design", str(MEMS_FILE), "--duration", "100", "--grid-points", "2", "--refine", "0",
             "--gain-fraction", "1", "-o", "c.yaml", "--report", "rep", "-q", cwd=tmp_path)
    line = refused(r, "--duration")
    assert "GiB" in line
    per = float(re.search(r"measured ([0-9.]+) bytes per sample", line).group(1))
    # two simulations held for the comparison, each with open and closed loop x, y, u per sample
    assert per >= 2 * 2 * 8 * (MEMS_STATES + 2 * MEMS_IO)
    assert largest_value(line) * RATE * (per - 0.5) <= budget.MAX_BYTES  # per is printed rounded
    nothing_written(tmp_path)


def test_df_past_its_kernel_steps_is_refused(tmp_path):
    r = higs("df", "--k-h", "1", "--omega-h", "100", "--sample-rate-hz", "1e12", "--plot", "x.png", cwd=tmp_path)
    refused(r, "--sample-rate-hz")
    nothing_written(tmp_path)


SLOW_PLANT = """name: slow_mode
state_space:
  A: [[0.0, 1.0], [-1.0e-6, -2.0e-4]]
  B: [[0.0], [1.0]]
  C: [[1.0, 0.0]]
  D: [[0.0]]
implementation:
  sample_rate_hz: 80000
"""
SLOW_CTRL = """name: slow_ctrl
controller:
  type: higs
  k_h: [1.0e-7]
  omega_h: [1.0e-4]
"""


@pytest.mark.parametrize("engine", [("--sampled",), ("--engine", "discrete")])
def test_sampled_freq_on_a_very_slow_mode_is_refused(tmp_path, engine):
    inputs = tmp_path / "in"
    inputs.mkdir()
    (inputs / "slow.yaml").write_text(SLOW_PLANT)
    (inputs / "ctrl.yaml").write_text(SLOW_CTRL)
    work = tmp_path / "work"
    work.mkdir()
    r = higs("freq", str(inputs / "slow.yaml"), "--controller", str(inputs / "ctrl.yaml"), *engine,
             "--report", "rep", "--json", "f.json", cwd=work)
    refused(r, "sample_rate_hz")
    nothing_written(work)


def test_sample_cap_boundary_is_exact_and_refused_before_any_run():
    calls = []

    def run(n):
        calls.append(n)

    cap = budget.MAX_CONTINUOUS_SAMPLES
    assert budget.check_run_budget(run, cap, argument="d", what="w", probe=(400, 1200), max_samples=cap) is not None
    calls.clear()
    with pytest.raises(ArgumentError, match="largest accepted value is 1.25 s"):
        budget.check_run_budget(run, cap + 1, argument="d", what="w", probe=(400, 1200), max_samples=cap,
                                per_unit=RATE, unit=" s")
    assert calls == []


@given(st.floats(1e-300, 1e300))
def test_floor3_never_rounds_up(x):
    v = budget.floor3(x)
    assert v <= x and v >= x * (1 - 1e-2) * (1 - 1e-15)


def test_runs_bound_holds_for_a_real_sweep():
    """Second method: the runs a real design made never exceed the bound counted beforehand."""
    from higs_cli.io.files import load_plant
    from higs_cli.synthesis import design_controller as design
    from higs_cli.synthesis.options import DesignOptions

    plant = load_plant(plants_dir() / "undamped_oscillator.yaml")
    opts = DesignOptions(grid_points=4, refine_rounds=1)
    res = design(plant, opts)
    bound = design_budget.runs_bound(plant, res.controller.type, opts)
    assert 0 < res.sweep.n_runs <= bound
    # the coarse product alone: 4 gain fractions x 4 grid points (one channel)
    assert bound >= len(opts.gain_fractions) * 4


def test_design_largest_accepted_duration_is_accepted_and_just_past_refused(mems_plant):
    from higs_cli.synthesis.core import resolve_scenario, sweep_implementation
    from higs_cli.synthesis.options import DesignOptions

    opts = DesignOptions(adapt_scenario=False)
    sc, _ = resolve_scenario(mems_plant, opts)
    imp, _ = sweep_implementation(mems_plant, opts, sc.duration_s)
    with pytest.raises(ArgumentError) as info:
        design_budget.check_design_budget(mems_plant, "multi_higs", opts, replace(sc, duration_s=100.0), imp)
    most = largest_value(str(info.value))
    design_budget.check_design_budget(mems_plant, "multi_higs", opts, replace(sc, duration_s=most), imp)
    with pytest.raises(ArgumentError, match="lane-samples"):
        design_budget.check_design_budget(mems_plant, "multi_higs", opts, replace(sc, duration_s=most * 1.01), imp)
    assert math.isfinite(most) and np.isclose(float(imp.sample_rate_hz), RATE)
