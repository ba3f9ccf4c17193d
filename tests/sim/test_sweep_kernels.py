"""The sweep's lock-step kernel (higs_cli.sim.kernels.sweep_chunk) against single runs.

Each lane of a sweep runs the single run's arithmetic, so its outputs are the single run's bits:
the peak, the overshoot and the settling
time of a sweep run equal those ``simulate`` computes from the stored trajectory exactly, the IAE
(a running sum against numpy's pairwise sum) to round-off.
"""

from __future__ import annotations

import numpy as np
import pytest

import higs_cli
from higs_cli.controller import Controller
from higs_cli.plant import Implementation, Plant, StateSpace
from higs_cli.sim import Scenario, simulate, sweep

FIELDS = ("settling_time_s", "overshoot_pct", "iae", "peak", "diverged", "settled")


def _modal(n_modes, m, seed):
    """Collocated modal plant (negative imaginary): y = sum_i b_i b_i^T / (s^2 + 2 z w s + w^2) u."""
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * np.sort(rng.uniform(40, 400, n_modes))
    n = 2 * n_modes
    A = np.zeros((n, n))
    Bm = rng.uniform(0.3, 1.0, (n_modes, m))
    B = np.zeros((n, m))
    for i, wi in enumerate(w):
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[0, 1], [-wi ** 2, -0.04 * wi]]
        B[2 * i + 1] = Bm[i] * wi ** 2 / n_modes
    C = np.zeros((m, n))
    C[:, 0::2] = Bm.T
    return Plant(name=f"modal{n}", ss=StateSpace(A, B, C, np.zeros((m, m))))


def _stable_gains(plant, c, runs):
    G0 = np.linalg.eigvalsh(-plant.ss.C @ np.linalg.solve(plant.ss.A, plant.ss.B)).max()
    return np.full((runs, c), 0.5 / G0 ** (1 / c))   # k G(0) < 1: the loop at rest is stable


def _assert_sweep_is_single_runs(plant, ctype, k_h, omega_h, sc, imp, res, rows=(0, 1, 2)):
    """Second method: sweep runs against single runs of the engine and their stored-trajectory metrics."""
    assert not res.diverged.any()
    for r in rows:
        one = simulate(plant, Controller(ctype, tuple(k_h[r]), tuple(omega_h[r])), sc, implementation=imp)
        for i, mt in enumerate(one.metrics["closed_loop"]):
            assert res.peak[r, i] == mt.peak
            assert res.iae[r, i] == pytest.approx(mt.iae, rel=1e-12)
            if mt.settling_time_s is not None:
                assert res.settling_time_s[r, i] == mt.settling_time_s
                assert res.overshoot_pct[r, i] == mt.overshoot_pct


def _case(modes, m, ctype, delay, limit, duration_s):
    """A modal plant of ``modes`` modes and ``m`` channels, 3 stable gain/omega_h rows, the implementation."""
    plant = _modal(modes, m, seed=modes + 10 * m)
    c = 2 if ctype == "cascade_higs" else m
    omega_h = np.outer([0.5, 1.0, 2.0], np.full(c, 300.0))
    imp = Implementation(20000, delay_samples=delay, output_limit=limit)
    return plant, _stable_gains(plant, c, 3), omega_h, Scenario(kind="pulse", duration_s=duration_s), imp


CASES = [  # (modes, channels, controller type, delay, output limit)
    (1, 1, "higs", 2, None),
    (3, 2, "multi_higs", 0, (0.05, 0.05)),
    (2, 1, "cascade_higs", 1, None),
]


@pytest.mark.parametrize("modes,m,ctype,delay,limit", CASES)
def test_sweep_is_single_runs(modes, m, ctype, delay, limit):
    plant, k_h, omega_h, sc, imp = _case(modes, m, ctype, delay, limit, 0.1)
    res = sweep(plant.ss, ctype, k_h, omega_h, sc, imp)
    _assert_sweep_is_single_runs(plant, ctype, k_h, omega_h, sc, imp, res)


def test_mems_sweep_on_threads_and_padded_chunks_is_single_runs(mems_plant, paper_controller):
    k_h = np.tile(paper_controller.k_h, (40, 1))      # 40 runs: 5 chunks of 8 lanes
    omega_h = np.outer(np.geomspace(0.1, 10, 40), paper_controller.omega_h)
    sc, imp = Scenario(duration_s=0.05), Implementation(80000)
    one = sweep(mems_plant.ss, "multi_higs", k_h, omega_h, sc, imp, threads=1)
    two = sweep(mems_plant.ss, "multi_higs", k_h, omega_h, sc, imp, threads=2)
    part = sweep(mems_plant.ss, "multi_higs", k_h[:13], omega_h[:13], sc, imp)   # last chunk padded
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(two, f), getattr(one, f), err_msg=f)
        np.testing.assert_array_equal(getattr(part, f), getattr(one, f)[:13], err_msg=f)
    _assert_sweep_is_single_runs(mems_plant, "multi_higs", k_h, omega_h, sc, imp, one, rows=(0, 39))


@pytest.mark.parametrize("modes,m,ctype,delay,limit", [(9, 1, "cascade_higs", 1, None), (12, 2, "multi_higs", 0, (0.05, 0.05))])
def test_generic_sweep_of_larger_plants_is_single_runs(modes, m, ctype, delay, limit):
    """18 and 24 states (partial tiles of the kernel's products) against single runs."""
    plant, k_h, omega_h, sc, imp = _case(modes, m, ctype, delay, limit, 0.05)
    _assert_sweep_is_single_runs(plant, ctype, k_h, omega_h, sc, imp, sweep(plant.ss, ctype, k_h, omega_h, sc, imp))


def test_large_modal_sweep_is_single_runs():
    """The bundled 44-state 4x4 plant through ``sweep`` (32-lane chunks) against single runs."""
    plant = higs_cli.load_plant("large_modal_4x4")
    R = 128   # benchmarks/configs/large_modal_4x4_multi.yaml: k_h = 360 (k_h G(0) <= 0.5), 50 kHz
    k_h = np.full((R, 4), 360.0)
    omega_h = np.outer(np.geomspace(0.3, 3, R), np.full(4, 200.0))
    sc, imp = Scenario(kind="pulse", duration_s=0.01), Implementation(50000)
    res = sweep(plant.ss, "multi_higs", k_h, omega_h, sc, imp)
    _assert_sweep_is_single_runs(plant, "multi_higs", k_h, omega_h, sc, imp, res, rows=(5, 127))
