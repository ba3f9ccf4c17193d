"""Budget of a design's omega_h sweep, checked before any run: total work and measured memory.

The sweep runs every point of its grid (plus refinement and robustness runs) over the whole
scenario, so its time grows with runs x samples per run and its memory with the samples of one
run (the open-loop trajectory the metrics are normalized by, the input arrays the batch kernel
reads). Two documented limits:

- :data:`MAX_SWEEP_WORK` lane-samples (runs x samples per run, x ``(n/8)^2`` above 8 plant
  states, the cost of one step growing as n^2): an upper bound on the runs is counted from the
  grid before anything runs, so the limit does not depend on the machine;
- the measured memory: the duration-dependent part of the design (open-loop metrics, one
  sweep run, and the two simulations that ``design --report`` / ``--compare`` keep at once for
  the comparison) is run on two short durations under tracemalloc
  (:func:`higs_cli.io.budget.measure`), and a projected peak past :data:`higs_cli.io.budget.MAX_BYTES`
  is refused. Counting the comparison always keeps the limit one value per request, whatever
  the shell does with the result.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from higs_cli.errors import ArgumentError, HigsError
from higs_cli.io.budget import MAX_BYTES, PROBE_SAMPLES, floor3, measure, probing

MAX_SWEEP_WORK = 1e9   # lane-samples per design: minutes of sweep on the development machine


def state_weight(n_states: int) -> float:
    """Cost of one sample relative to a plant of at most 8 states (one step is ~n^2)."""
    return max(1.0, (n_states / 8.0) ** 2)


def sweep_runs_bound(n_channels: int, grid_sizes: list[int], fractions: tuple[float, ...],
                     refine_rounds: int) -> int:
    """An upper bound on the runs of :func:`higs_cli.synthesis.sweep.run_sweep` (points that repeat
    or are not admissible are skipped there, so the sweep runs at most this many)."""
    from higs_cli.synthesis import sweep as sw

    c = n_channels
    grid = [np.ones(int(s)) for s in grid_sizes]
    if c <= 2 or len(fractions) * math.prod(grid_sizes) <= sw.MAX_FULL_GRID:
        coarse = len(fractions) * math.prod(grid_sizes)
    else:
        coarse = len(sw.coarse_points(grid, fractions)[0])
    fr = sorted(fractions)
    df = float(np.min(np.diff(fr))) if len(fr) > 1 else 0.0
    per_round = max(len(sw.refine_points(np.ones(c), f, np.ones(c), df, fractions)) for f in fractions)
    # _robustness: every sign combination up to two channels, one channel at a time beyond
    w_dirs = 3 ** c - 1 if c <= 2 else 2 * c
    k_dirs = 3 ** c - 1 if c <= 2 else 2
    return coarse + max(0, int(refine_rounds)) * per_round + len(sw.ROBUST_RADII) * w_dirs + k_dirs


def runs_bound(plant: Any, ctype: str, options: Any) -> int:
    """Upper bound on the sweep runs of ``design(plant, options)`` (0 without a sweep)."""
    from higs_cli.synthesis.resonance import first_resonance

    if options.omega_h is not None or plant.ss is None:
        return 0
    c = 2 if ctype == "cascade_higs" else int(np.size(first_resonance(plant.ss)))
    if options.grid is not None:
        sizes = [len(g) for g in options.grid]
        sizes = sizes * c if len(sizes) == 1 else sizes
    else:
        sizes = [int(options.grid_points)] * c
    fractions = (1.0,) if options.gains_fixed else tuple(options.gain_fractions)
    return sweep_runs_bound(c, sizes, fractions, options.refine_rounds)


def check_design_budget(plant: Any, ctype: str, options: Any, scenario: Any, implementation: Any) -> None:
    """Refuse a design whose sweep work or projected memory passes the documented limits.

    Raises
    ------
    ArgumentError
        On ``scenario.duration_s``, stating the largest accepted duration for this request.
    """
    fs = implementation.sample_rate_hz
    if probing() or plant.ss is None or not fs:
        return
    fs = float(fs)
    T = float(scenario.duration_s)
    n = T * fs
    if not math.isfinite(n):
        raise ArgumentError("scenario.duration_s", f"{T:g} s at {fs:g} Hz: infinitely many samples per run")
    runs = runs_bound(plant, ctype, options)
    weight = state_weight(plant.ss.n_states)
    work = runs * n * weight
    if work > MAX_SWEEP_WORK:
        most = MAX_SWEEP_WORK / (runs * weight)
        raise ArgumentError("scenario.duration_s", f"{T:g} s at {fs:g} Hz is {n:.3g} samples per run; the sweep "
                            f"(up to {runs} runs) needs {work:.3g} lane-samples, at most {MAX_SWEEP_WORK:.0e}: the "
                            f"largest accepted value is {floor3(most / fs):g} s (fewer grid points or refine "
                            "rounds allow more)")
    if not n > 4 * PROBE_SAMPLES[1]:
        return
    per, _sec, base = measure(_probe_run(plant, ctype, scenario, implementation), PROBE_SAMPLES)
    peak = base + per * n
    if peak > MAX_BYTES:
        most = max(0.0, (MAX_BYTES - base) / max(per, 1e-9))
        raise ArgumentError("scenario.duration_s", f"{T:g} s at {fs:g} Hz is {n:.3g} samples per run, about "
                            f"{peak / 2**30:.3g} GiB (measured {per:.0f} bytes per sample); at most "
                            f"{MAX_BYTES / 2**30:g} GiB: the largest accepted value is {floor3(most / fs):g} s")


def _probe_run(plant: Any, ctype: str, scenario: Any, implementation: Any):
    """``run(n)``: what the design allocates per sample, on ``n`` samples (open-loop metrics, one
    sweep run, then two simulations held together as in the comparison of the report)."""
    from higs_cli.controller import Controller
    from higs_cli.sim import simulate
    from higs_cli.sim.batch import sweep
    from higs_cli.synthesis.core import open_loop_metrics
    from higs_cli.synthesis.resonance import first_resonance

    c = 2 if ctype == "cascade_higs" else int(np.size(first_resonance(plant.ss)))
    fs = float(implementation.sample_rate_hz)
    k = np.full((1, c), 1e-3)
    w = np.full((1, c), 1.0)
    ctrl = Controller(type=ctype, k_h=(1e-3,) * c, omega_h=(1.0,) * c, implementation=implementation)

    def run(n: int) -> None:
        T = n / fs
        sc = replace(scenario, duration_s=T, start_s=min(scenario.start_s, T / 2))
        try:
            open_loop_metrics(plant, sc, implementation)
            sweep(plant.ss, ctype, k, w, sc, implementation)
            designed = simulate(plant, ctrl, sc, implementation=implementation)
            reference = simulate(plant, ctrl, sc, implementation=implementation)
            del designed, reference
        except HigsError:
            pass  # a short run that fails still measured its allocations
    return run
