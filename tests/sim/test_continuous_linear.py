"""Continuous engine vs independent linear references and the HIGS describing function."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal
from scipy.linalg import expm
from scipy.optimize import brentq

from higs_cli.controller import Controller
from higs_cli.errors import InputError
from higs_cli.plant import StateSpace
from higs_cli.sim.continuous import simulate_continuous
from higs_cli.sim.scenarios import Scenario
from higs_cli.sim.trajectory import MODE_GAIN, MODE_INTEGRATOR


def test_open_loop_pulse_matches_lsim(mems_plant):
    """Open loop MEMS under the paper's pulse train = scipy lsim with ZOH input (edges on the grid)."""
    ss = mems_plant.ss
    sc = Scenario(kind="pulse", duration_s=0.06)
    tr = simulate_continuous(ss, None, sc, output_dt=1e-5)
    assert tr.t.size == 6001 and tr.events == 0 and tr.x_h.shape == (6001, 0)
    w = sc.input_at(tr.t, 2)
    np.testing.assert_array_equal(tr.w, w)
    _, y, _ = signal.lsim((ss.A, ss.B, ss.C, ss.D), w, tr.t, interp=False)
    scale = np.max(np.abs(y))
    assert np.max(np.abs(tr.y - y)) <= 1e-9 * scale
    np.testing.assert_allclose(tr.u, w)


def test_open_loop_sine_matches_lsim(mems_plant):
    """Sine input (exact harmonic exosystem) vs lsim with linear interpolation on a fine grid."""
    ss = mems_plant.ss
    sc = Scenario(kind="sine", duration_s=0.004, frequency_hz=2000.0, amplitude=0.1, start_s=0.0005)
    tr = simulate_continuous(ss, None, sc, output_dt=2e-8)
    _, y, _ = signal.lsim((ss.A, ss.B, ss.C, ss.D), sc.input_at(tr.t, 2), tr.t)
    # lsim's linear interpolation of the sine: error ~ (omega dt)^2/8 relative, ~1e-9 here
    assert np.max(np.abs(tr.y - y)) <= 2e-7 * np.max(np.abs(y))


def test_open_loop_initial_is_matrix_exponential(mems_plant):
    ss = mems_plant.ss
    x0 = (1e-4, -2e-4, 3e-4, 5e-5)
    tr = simulate_continuous(ss, None, Scenario(kind="initial", duration_s=0.002, x0=x0), output_dt=1e-4)
    ref = np.array([expm(ss.A * t) @ np.array(x0) for t in tr.t])
    assert np.max(np.abs(tr.x - ref)) <= 1e-11 * np.max(np.abs(ref))


def test_single_switch_into_gain_mode_matches_two_phase_closed_form():
    """G = 1/(s+1), step w = 1: integrator phase until x_h = k e, then u = k e for good.

    Reference: phase 1 by the matrix exponential of [x, x_h] with brentq on x_h - k e, phase 2 by
    lsim of the linear loop A + B k C (the HIGS replaced by a fixed gain)."""
    k, om = 0.5, 50.0
    ss = StateSpace(np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]), np.zeros((1, 1)))
    ctrl = Controller("higs", (k,), (om,))
    sc = Scenario(kind="step", duration_s=3.0, amplitude=1.0, start_s=0.0)
    tr = simulate_continuous(ss, ctrl, sc, output_dt=1e-3)
    # phase 1: d/dt [x, x_h, w] = [[-1, 1, 1], [om, 0, 0], [0, 0, 0]]
    M1 = np.array([[-1.0, 1.0, 1.0], [om, 0.0, 0.0], [0.0, 0.0, 0.0]])
    v0 = np.array([0.0, 0.0, 1.0])

    def gap(t):
        x, xh, _ = expm(M1 * t) @ v0
        return k * x - xh

    t1 = brentq(gap, 1e-3, 0.2, xtol=1e-15)
    x1 = (expm(M1 * t1) @ v0)[0]
    assert 0.9 * 2 * k / om < t1 < 1.5 * 2 * k / om      # order of magnitude of the guard
    late = tr.t > t1
    # phase 2 closed form of dx = (k - 1) x + 1 (the loop with the HIGS replaced by the gain k)
    lam, tau = k - 1.0, tr.t[late] - t1
    y2 = np.exp(lam * tau) * x1 + (np.exp(lam * tau) - 1) / lam
    np.testing.assert_allclose(tr.y[late, 0], y2, rtol=1e-9, atol=1e-12)
    early = tr.t <= t1
    ref1 = np.array([(expm(M1 * t) @ v0)[:2] for t in tr.t[early]])
    np.testing.assert_allclose(tr.x[early, 0], ref1[:, 0], rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(tr.x_h[early, 0], ref1[:, 1], rtol=1e-9, atol=1e-14)
    assert np.all(tr.mode[early, 0] == MODE_INTEGRATOR) and np.all(tr.mode[late, 0] == MODE_GAIN)
    assert tr.events == 1
    np.testing.assert_allclose(tr.x_h[late, 0], k * tr.y[late, 0], rtol=1e-12)


def _df_closed_form(k, om, w):
    g = 2 * np.arctan(k * w / om)
    return (k / np.pi) * (np.pi - g + np.sin(g) + 1j * (1 + np.cos(g) - g * om / (k * w)))


@pytest.mark.parametrize("ratio", [0.3, 1.0, 5.0])
def test_element_first_harmonic_matches_describing_function(ratio):
    """HIGS alone (input from an undriven oscillator 'plant'), first harmonic vs docs/theory.md §5."""
    W, a = 2 * np.pi * 50.0, 0.7
    k = 2.0
    om = k * W / ratio                         # k_h w / omega_h = ratio
    ss = StateSpace(np.array([[0.0, W], [-W, 0.0]]), np.zeros((2, 1)), np.array([[1.0, 0.0]]), np.zeros((1, 1)))
    period = 2 * np.pi / W
    nper = 8192
    sc = Scenario(kind="initial", duration_s=2 * period, x0=(0.0, a))
    tr = simulate_continuous(ss, Controller("higs", (k,), (om,)), sc, output_dt=period / nper)
    np.testing.assert_allclose(tr.e[:, 0], a * np.sin(W * tr.t), atol=1e-12)
    # the projected integrator: sector at every sample
    assert np.all(tr.x_h[:, 0] * (k * tr.e[:, 0] - tr.x_h[:, 0]) >= -1e-12 * k * a * a)
    sl = slice(nper, 2 * nper)                 # second period (periodic from the first zero crossing)
    u, th = tr.x_h[sl, 0], W * tr.t[sl]
    b1 = 2 * np.mean(u * np.sin(th))
    a1 = 2 * np.mean(u * np.cos(th))
    D = (b1 + 1j * a1) / a
    ref = _df_closed_form(k, om, W)
    assert abs(D - ref) <= 1e-6 * abs(ref)
    # two switches per period (sector entry at the switching angle gamma, zero crossing); the
    # zero crossing at the very end is not simulated: 4 + 3
    assert tr.events == 7
    g = 2 * np.arctan(k * W / om)
    first_gain = tr.t[np.argmax(tr.mode[:, 0] == MODE_GAIN)]
    assert 0 <= first_gain - g / W < period / nper + 1e-15


def test_feedthrough_closed_loop_rejected():
    ss = StateSpace(np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[0.1]]))
    with pytest.raises(InputError) as ei:
        simulate_continuous(ss, Controller("higs", (0.5,), (10.0,)), Scenario(kind="step", duration_s=1.0),
                            source="p.yaml")
    assert ei.value.field == "state_space.D" and "continuous engine needs D = 0" in str(ei.value)
    # open loop with feedthrough is fine: y = C x + D w
    tr = simulate_continuous(ss, None, Scenario(kind="step", duration_s=1.0, amplitude=1.0), output_dt=0.01)
    np.testing.assert_allclose(tr.y[:, 0], 1 - np.exp(-tr.t) + 0.1, rtol=1e-10)


def test_file_input_matches_lsim(mems_plant):
    """File inputs are piecewise linear (np.interp): exact exosystem, lsim with interp=True is exact too."""
    ss = mems_plant.ss
    ft = np.linspace(0.0, 0.003, 31)
    fw = np.column_stack([0.1 * np.sin(2 * np.pi * 1000 * ft), 0.05 * np.cos(2 * np.pi * 700 * ft)])
    sc = Scenario(kind="file", duration_s=0.003, file_t=ft, file_w=fw)
    tr = simulate_continuous(ss, None, sc, output_dt=1e-5)
    np.testing.assert_allclose(tr.w, sc.input_at(tr.t, 2), atol=1e-15)
    _, y, _ = signal.lsim((ss.A, ss.B, ss.C, ss.D), tr.w, tr.t)
    assert np.max(np.abs(tr.y - y)) <= 1e-9 * np.max(np.abs(y))


def test_result_does_not_depend_on_the_guard_step(mems_plant, paper_controller):
    """Exact arcs: a 3x finer guard-sampling step changes nothing but round-off."""
    sc = Scenario(kind="pulse", duration_s=0.03, frequency_hz=50.0, start_s=0.001)
    a = simulate_continuous(mems_plant.ss, paper_controller, sc, output_dt=1e-5)
    b = simulate_continuous(mems_plant.ss, paper_controller, sc, output_dt=1e-5, max_step=1e-5 / 7)
    assert a.events == b.events and a.events > 20
    assert np.max(np.abs(a.y - b.y)) <= 1e-9 * np.max(np.abs(a.y))
    np.testing.assert_array_equal(a.mode, b.mode)


def test_unstable_loop_is_cut_without_nan():
    """k G(0) = 2 > 1: the gain-mode loop is unstable; the run stops, flagged, with no NaN."""
    ss = StateSpace(np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]), np.zeros((1, 1)))
    tr = simulate_continuous(ss, Controller("higs", (2.0,), (50.0,)),
                             Scenario(kind="step", duration_s=60.0, amplitude=1.0), output_dt=0.01)
    assert tr.diverged and tr.t[-1] < 60.0 and tr.t.size > 100
    assert np.all(np.isfinite(tr.y)) and np.all(np.isfinite(tr.x_h))
    assert tr.y[-1, 0] > 1e8


def test_badly_scaled_realization_gives_the_same_closed_loop(mems_plant, paper_controller):
    """y, e, u are invariant under x = T z; a 1e4 diagonal scaling makes A strongly non-normal
    (||A||_1 ~ 1.7e7 vs |eig| ~ 2.3e4), which the step bound on ||M|| hf must absorb."""
    ss = mems_plant.ss
    T = np.diag([100.0, 1.0, 0.01, 1.0])
    Ti = np.linalg.inv(T)
    s2 = StateSpace(Ti @ ss.A @ T, Ti @ ss.B, ss.C @ T, ss.D)
    sc = Scenario(kind="pulse", duration_s=0.03, frequency_hz=50.0)
    a = simulate_continuous(ss, paper_controller, sc, output_dt=1e-5)
    b = simulate_continuous(s2, paper_controller, sc, output_dt=1e-5)
    assert np.max(np.abs(a.y - b.y)) <= 1e-10 * np.max(np.abs(a.y))
    assert np.max(np.abs(a.x_h - b.x_h)) <= 1e-10 * np.max(np.abs(a.x_h))
    assert abs(a.events - b.events) <= 2
