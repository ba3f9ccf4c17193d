"""Linear parts of the discrete engine against scipy.signal (independent ZOH and recursion)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from higs_cli.controller import Controller
from higs_cli.plant import Implementation, StateSpace
from higs_cli.sim.discrete import simulate_discrete
from higs_cli.sim.scenarios import Scenario


def _dlsim(ss: StateSpace, T: float, w: np.ndarray, x0=None):
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((ss.A, ss.B, ss.C, ss.D), T, method="zoh")
    _, y, x = signal.dlsim((Ad, Bd, Cd, Dd, T), w, x0=x0)
    return y, x, Ad, Bd


def test_open_loop_matches_dlsim(mems_plant):
    """MEMS open loop, pulse train on both inputs: same samples as scipy's ZOH + dlsim."""
    imp = Implementation(sample_rate_hz=80000)
    sc = Scenario(kind="pulse", duration_s=0.12, amplitude=0.1, frequency_hz=20.0, duty=0.3)
    tr = simulate_discrete(mems_plant.ss, None, sc, imp)
    y_ref, x_ref, _, _ = _dlsim(mems_plant.ss, 1 / 80000, tr.w)
    scale = np.max(np.abs(y_ref))
    assert np.max(np.abs(tr.y - y_ref)) <= 1e-10 * scale
    assert np.max(np.abs(tr.x - x_ref)) <= 1e-10 * np.max(np.abs(x_ref))
    np.testing.assert_array_equal(tr.u, tr.w)


def test_open_loop_feedthrough_and_channels():
    """A plant with D != 0 and one driven channel: y = C x + D u sample by sample."""
    A = np.array([[-3.0, 1.0], [0.0, -5.0]])
    B = np.array([[1.0, 0.0], [0.5, 1.0]])
    C = np.array([[1.0, 0.0], [0.0, 2.0]])
    D = np.array([[0.1, 0.0], [0.0, 0.2]])
    ss = StateSpace(A, B, C, D)
    sc = Scenario(kind="sine", duration_s=2.0, amplitude=1.0, frequency_hz=1.3, channels=(1,))
    tr = simulate_discrete(ss, None, sc, Implementation(sample_rate_hz=200))
    assert np.all(tr.w[:, 0] == 0) and np.any(tr.w[:, 1] != 0)
    y_ref, _, _, _ = _dlsim(ss, 1 / 200, tr.w)
    assert np.max(np.abs(tr.y - y_ref)) <= 1e-12 * np.max(np.abs(y_ref))


def _overdamped_2x2():
    """Two overdamped collocated channels with positive coupling: all impulse responses >= 0."""
    A = np.array([[0, 1, 0, 0], [-2.0, -3.0, 0, 0], [0, 0, 0, 1], [0, 0, -6.0, -5.0]])
    B = np.array([[0, 0], [1.0, 0.2], [0, 0], [0.3, 1.0]])
    C = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    return StateSpace(A, B, C, np.zeros((2, 2)))


def test_gain_mode_loop_matches_linear_feedback():
    """HIGS with a huge omega_h sits in gain mode, u = K y: the loop is x+ = (Ad + Bd K C) x + Bd w.

    With positive outputs the projection onto k e is active from the second sample on (u_0 = u_1 = w:
    x_h starts at 0 and integrates e_0 = 0 first), so the reference starts from the state at k = 2.
    """
    ss = _overdamped_2x2()
    T = 1e-3
    K = np.diag([0.8, 2.5])            # K^-1 - G(0) > 0: G(0) = diag(0.5, 1/6) plus coupling
    ctrl = Controller("multi_higs", k_h=(0.8, 2.5), omega_h=(1e12, 1e12))
    sc = Scenario(kind="step", duration_s=30.0, amplitude=1.0)
    tr = simulate_discrete(ss, ctrl, sc, Implementation(sample_rate_hz=1 / T))
    assert np.all(tr.y[1:] > 0)
    Ad, Bd, Cd, _, _ = signal.cont2discrete((ss.A, ss.B, ss.C, ss.D), T, method="zoh")
    x2 = tr.x[2]
    _, y_ref, _ = signal.dlsim((Ad + Bd @ K @ Cd, Bd, Cd, np.zeros((2, 2)), T), tr.w[2:], x0=x2)
    assert np.max(np.abs(tr.y[2:] - y_ref)) <= 1e-9 * np.max(np.abs(y_ref))
    np.testing.assert_allclose(tr.u[3:], tr.w[3:] + tr.y[3:] @ K, rtol=1e-12, atol=1e-15)
    assert np.all(tr.mode[3:] == 1)
    # the steady state is the DC gain of the gain-mode loop, (I - G0 K)^-1 G0 w
    G0 = -ss.C @ np.linalg.solve(ss.A, ss.B)
    y_ss = np.linalg.solve(np.eye(2) - G0 @ K, G0 @ np.ones(2))
    np.testing.assert_allclose(tr.y[-1], y_ss, rtol=1e-4)


def test_closed_loop_with_feedthrough_is_rejected():
    from higs_cli.errors import InputError

    ss = StateSpace(np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[0.5]]))
    with pytest.raises(InputError, match="D = 0") as ei:
        simulate_discrete(ss, Controller("higs", (0.5,), (10.0,)), Scenario(kind="step"), Implementation(1000.0),
                          source="p.yaml")
    assert ei.value.source == "p.yaml" and ei.value.field == "state_space.D"
