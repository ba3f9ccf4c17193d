"""The parallel sweep gives the same metrics as single runs (metrics of the stored trajectory)."""

from __future__ import annotations

import numpy as np
import pytest

from higs_cli.controller import Controller
from higs_cli.plant import Implementation, Plant, StateSpace
from higs_cli.sim import Scenario, simulate, sweep


def _compare(plant, ctype, k_h, omega_h, sc, imp):
    res = sweep(plant.ss, ctype, k_h, omega_h, sc, imp)
    assert res.steps == int(round(sc.duration_s * imp.sample_rate_hz)) + 1
    T = 1 / imp.sample_rate_hz
    for r in range(k_h.shape[0]):
        ctrl = Controller(ctype, tuple(k_h[r]), tuple(omega_h[r]))
        single = simulate(plant, ctrl, sc, implementation=imp).metrics["closed_loop"]
        for i, m in enumerate(single):
            if m.settling_time_s is None:
                assert np.isnan(res.settling_time_s[r, i])
            else:
                assert abs(res.settling_time_s[r, i] - m.settling_time_s) <= 1.01 * T
                assert res.overshoot_pct[r, i] == pytest.approx(m.overshoot_pct, rel=1e-9, abs=1e-9)
                assert bool(res.settled[r, i]) == bool(m.settled)
            assert res.iae[r, i] == pytest.approx(m.iae, rel=1e-9)
            assert res.peak[r, i] == pytest.approx(m.peak, rel=1e-12)
    assert not res.diverged.any()
    return res


def test_sweep_equals_single_runs_mems(mems_plant, paper_controller):
    """Size-specialized path (4 states, 2 channels); 11 runs so the last lane chunk is padded."""
    f = np.geomspace(0.1, 10, 11)
    k_h = np.tile(paper_controller.k_h, (11, 1)) * np.linspace(0.6, 1.0, 11)[:, None]
    omega_h = np.outer(f, paper_controller.omega_h)
    res = _compare(mems_plant, "multi_higs", k_h, omega_h, Scenario(duration_s=0.1), Implementation(80000))
    assert res.settled.all()


def test_sweep_equals_single_runs_generic_delay(mems_plant, paper_controller):
    """Generic kernel (delay 1, output limit) on the MEMS plant."""
    f = np.array([0.3, 1.0, 3.0])
    k_h = np.tile(paper_controller.k_h, (3, 1))
    omega_h = np.outer(f, paper_controller.omega_h)
    imp = Implementation(80000, delay_samples=1, output_limit=(0.2,))
    _compare(mems_plant, "multi_higs", k_h, omega_h, Scenario(duration_s=0.1), imp)


def _siso_plant():
    w1, w2, z = 2 * np.pi * 50, 2 * np.pi * 170, 0.01
    A = np.array([[0, 1, 0, 0], [-w1 ** 2, -2 * z * w1, 0, 0], [0, 0, 0, 1], [0, 0, -w2 ** 2, -2 * z * w2]])
    B = np.array([[0.0], [w1 ** 2], [0.0], [0.5 * w2 ** 2]])
    C = np.array([[1.0, 0.0, 1.0, 0.0]])
    return Plant(name="siso", ss=StateSpace(A, B, C, np.zeros((1, 1))), implementation=Implementation(20000))


def test_sweep_equals_single_runs_cascade_and_sine():
    plant = _siso_plant()                      # G(0) = 1.5
    k_h = np.array([[0.8, 0.7], [0.5, 1.0], [0.9, 0.6]])      # k1 k2 G0 < 1
    omega_h = np.array([[300.0, 400.0], [200.0, 500.0], [300.0, 350.0]])   # k2 w1 <= k1 w2
    imp = Implementation(20000)
    _compare(plant, "cascade_higs", k_h, omega_h, Scenario(kind="step", duration_s=0.5, amplitude=0.3), imp)
    _compare(plant, "cascade_higs", k_h, omega_h, Scenario(kind="sine", duration_s=0.2, frequency_hz=60.0), imp)
    _compare(plant, "higs", 0.6 * k_h[:, :1], omega_h[:, :1], Scenario(kind="pulse", duration_s=0.3), imp)  # k G0 < 1


def test_sweep_flags_divergence_without_nan_elsewhere():
    """k_h G(0) > 1 in positive feedback is unstable (a real pole crosses into the right half plane)."""
    plant = Plant(name="lag", ss=StateSpace(np.array([[-50.0]]), np.array([[50.0]]), np.array([[1.0]]), np.zeros((1, 1))))
    k_h = np.array([[0.5], [40.0], [0.9]])
    omega_h = np.full((3, 1), 1e4)
    res = sweep(plant.ss, "higs", k_h, omega_h, Scenario(kind="step", duration_s=2.0), Implementation(2000))
    assert list(res.diverged) == [False, True, False]
    assert np.isnan(res.iae[1]).all() and np.isfinite(res.iae[[0, 2]]).all()
