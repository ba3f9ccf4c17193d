"""Continuous engine: the paper's storage W, sector, continuity, and the Zeno traps of docs/theory.md §7."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from higs_cli.controller import Controller
from higs_cli.plant import StateSpace
from higs_cli.sim.continuous import closed_loop_storage, simulate_continuous
from higs_cli.sim.continuous_storage import dissipation_max_violation, higs_dissipation, storage_max_increase
from higs_cli.sim.scenarios import Scenario
from higs_cli.sim.trajectory import MODE_GAIN


def modal(omega, zeta, phi):
    """Collocated modal plant sum_i phi_i phi_i^T / (s^2 + 2 zeta_i omega_i s + omega_i^2), state (q_i, dq_i)
    and its NI-lemma certificate in closed form: Y = blkdiag(diag(1/omega_i^2, 1))
    (B + A Y C^T = 0 and A Y + Y A^T = blkdiag(0, -4 zeta_i omega_i) <= 0)."""
    phi = np.atleast_2d(np.asarray(phi, float))
    nm = len(omega)
    A = np.zeros((2 * nm, 2 * nm))
    B = np.zeros((2 * nm, phi.shape[0]))
    C = np.zeros((phi.shape[0], 2 * nm))
    Y = np.zeros((2 * nm, 2 * nm))
    for i, (w, z) in enumerate(zip(omega, zeta)):
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i] = -w * w
        A[2 * i + 1, 2 * i + 1] = -2 * z * w
        B[2 * i + 1] = phi[:, i]
        C[:, 2 * i] = phi[:, i]
        Y[2 * i, 2 * i] = 1 / w ** 2
        Y[2 * i + 1, 2 * i + 1] = 1.0
    ss = StateSpace(A, B, C, np.zeros((phi.shape[0], phi.shape[0])))
    assert np.allclose(B + A @ Y @ C.T, 0) and np.max(np.linalg.eigvalsh(A @ Y + Y @ A.T)) <= 1e-12
    return ss, Y


def check_invariants(ss, ctrl, Y, tr, k_e):
    W = closed_loop_storage(ss, ctrl, Y, tr.x, tr.x_h)
    assert W[0] > 0 and np.all(W >= -1e-12 * W[0])
    assert np.max(np.diff(W)) <= 1e-10 * W[0], np.max(np.diff(W)) / W[0]   # never increases
    assert W[-1] < 0.5 * W[0]                                              # and really decays
    # sector at every sample: x_h between 0 and k e
    xh, ke = tr.x_h, k_e * tr.e
    assert np.all(xh * (ke - xh) >= -1e-12 * np.max(ke ** 2))
    # x_h continuous: no sample-to-sample jump beyond what |dx_h/dt| <= max(omega|e|, k|de/dt|) allows
    dt = tr.t[1] - tr.t[0]
    rate = np.max(np.abs(np.diff(ke, axis=0)), axis=0) / dt
    assert np.all(np.max(np.abs(np.diff(xh, axis=0)), axis=0) <= 1.05 * np.maximum(rate, 0) * dt + 1e-15
                  + np.asarray(ctrl.omega_h) * np.max(np.abs(tr.e), axis=0) * dt)
    return W


def test_siso_higs_storage_never_increases():
    w, z = 2 * np.pi * 10, 0.01
    ss, Y = modal([w], [z], [[1.0]])
    k = 0.6 * w * w                      # k G(0) = 0.6 < 1
    ctrl = Controller("higs", (k,), (k * w / 2,))
    tr = simulate_continuous(ss, ctrl, Scenario(kind="initial", duration_s=0.5, x0=(1.0, 0.0)), output_dt=1e-4)
    check_invariants(ss, ctrl, Y, tr, np.array([k]))
    assert storage_max_increase(ss, ctrl, Y, tr.x, tr.x_h) <= 1e-10
    assert tr.events > 10 and np.any(tr.mode == MODE_GAIN)
    # trapezoid supply: exact in gain mode, sign-exact in integrator mode; the O(dt^2) error of the
    # intervals holding a switch is ~(omega_h dt)^2 |e|^2 dt-scale, i.e. 1e-6..1e-5 of V here
    assert dissipation_max_violation(tr.t, tr.e, tr.x_h, ctrl) <= 1e-4


def test_multi_higs_storage_on_collocated_modal_plant():
    ss, Y = modal([2 * np.pi * 10, 2 * np.pi * 17], [0.01, 0.02], [[1.0, 0.4], [0.3, -1.0]])
    G0 = ss.C @ Y @ ss.C.T
    kmax = 1 / np.max(np.linalg.eigvalsh(G0))
    k = np.array([0.5, 0.7]) * kmax
    ctrl = Controller("multi_higs", tuple(k), tuple(k * 2 * np.pi * 10))
    assert np.min(np.linalg.eigvalsh(np.diag(1 / k) - G0)) > 0
    tr = simulate_continuous(ss, ctrl, Scenario(kind="initial", duration_s=0.4, x0=(0.01, 0.0, -0.005, 0.3)),
                             output_dt=5e-5)
    check_invariants(ss, ctrl, Y, tr, k)
    assert np.all(np.sum(tr.mode == MODE_GAIN, axis=0) > 0)   # both channels switch
    d = higs_dissipation(tr.t, tr.e, tr.x_h, ctrl)
    assert np.max(d) <= 1e-6 * np.max(tr.x_h ** 2 / k)


def test_cascade_storage_never_increases():
    w = 2 * np.pi * 10
    ss, Y = modal([w], [0.02], [[1.0]])
    G0 = 1 / w ** 2
    k1 = k2 = np.sqrt(0.5 / G0)          # k1 k2 G(0) = 0.5 < 1
    w1, w2 = 0.5 * w * k2, w * k2        # k2 w1 <= k1 w2 (NNI cascade)
    ctrl = Controller("cascade_higs", (k1, k2), (w1, w2))
    assert not ctrl.cascade_violations()
    tr = simulate_continuous(ss, ctrl, Scenario(kind="initial", duration_s=0.5, x0=(1.0, 0.0)), output_dt=1e-4)
    W = closed_loop_storage(ss, ctrl, Y, tr.x, tr.x_h)
    assert np.max(np.diff(W)) <= 1e-10 * W[0] and W[-1] < 0.5 * W[0]
    e2 = tr.e[:, 1]
    np.testing.assert_allclose(e2, tr.x_h[:, 0], atol=1e-12 * np.max(np.abs(e2)))   # e2 = x1
    assert np.all(tr.x_h[:, 1] * (k2 * e2 - tr.x_h[:, 1]) >= -1e-12 * np.max((k2 * e2) ** 2))
    assert np.all(np.sum(tr.mode == MODE_GAIN, axis=0) > 0)


def reference_element(e, dt, k, om):
    """Independent reference: the HIGS on a given input, integrate-then-project at a tiny step."""
    xh = np.zeros(e.size)
    for i in range(e.size - 1):
        c = xh[i] + dt * om * e[i]
        lo, hi = sorted((0.0, k * e[i + 1]))
        xh[i + 1] = min(max(c, lo), hi)
    return xh


def oscillator(W, offset):
    """Undriven 'plant' whose output is e = offset + a sin(W t) (x0 = (0, a, offset))."""
    A = np.array([[0.0, W, 0.0], [-W, 0.0, 0.0], [0.0, 0.0, 0.0]])
    return StateSpace(A, np.zeros((3, 1)), np.array([[1.0, 0.0, 1.0]]), np.zeros((1, 1)))


def test_tangential_exits_are_not_missed():
    """e = 1 + 0.5 sin(W t) > 0 never crosses zero: gain mode is left only tangentially, when
    omega_h e^2 > k e de/dt stops holding (the window an adaptive solver can step over)."""
    W, k = 2 * np.pi * 100, 1.0
    om = 0.2 * W * k
    ss = oscillator(W, 1.0)
    period = 2 * np.pi / W
    nper = 2000
    tr = simulate_continuous(ss, Controller("higs", (k,), (om,)),
                             Scenario(kind="initial", duration_s=3 * period, x0=(0.0, 0.5, 1.0)),
                             output_dt=period / nper)
    sub = 100
    tt = np.arange(3 * nper * sub + 1) * (period / (nper * sub))
    xh_ref = reference_element(1.0 + 0.5 * np.sin(W * tt), tt[1] - tt[0], k, om)[::sub]
    assert np.max(np.abs(tr.x_h[:, 0] - xh_ref)) <= 2e-4 * k * 1.5
    gain = tr.mode[:, 0] == MODE_GAIN
    # every period has exactly one gain arc, entered at x_h = k e and left tangentially
    starts = np.nonzero(np.diff(gain.astype(int)) == 1)[0]
    stops = np.nonzero(np.diff(gain.astype(int)) == -1)[0]
    assert len(starts) == 3 and len(stops) == 3
    for i in stops:
        e, de = 1 + 0.5 * np.sin(W * tr.t[i]), 0.5 * W * np.cos(W * tr.t[i])
        assert abs(om * e - k * de) <= 2 * abs(0.5 * W * W) * k * (period / nper)   # the tangential guard
    assert tr.events <= 7


def test_many_zero_crossings_bounded_events():
    W = 2 * np.pi * 1000
    ss = oscillator(W, 0.0)
    nper = 300
    tr = simulate_continuous(ss, Controller("higs", (0.8,), (0.8 * W,)),
                             Scenario(kind="initial", duration_s=nper * 2 * np.pi / W, x0=(0.0, 1e-3, 0.0)),
                             output_dt=2 * np.pi / W / 64)
    # per half period: one sector entry (at the switching angle) and one zero crossing
    assert 4 * nper - 2 <= tr.events <= 4 * nper + 1


def test_double_zero_of_e_is_not_zeno():
    """e = 0.5 (1 - cos W t) touches zero with zero slope every period (a grazing zero crossing)."""
    W = 2 * np.pi * 50
    A = np.array([[0.0, W, 0.0], [-W, 0.0, 0.0], [0.0, 0.0, 0.0]])
    # x1 = sin, x2 = cos: e = 0.5 (x3 - x2) with x0 = (0, 1, 1)
    ss = StateSpace(A, np.zeros((3, 1)), np.array([[0.0, -0.5, 0.5]]), np.zeros((1, 1)))
    k, om = 1.0, 5 * W
    nper = 40
    tr = simulate_continuous(ss, Controller("higs", (k,), (om,)),
                             Scenario(kind="initial", duration_s=nper * 2 * np.pi / W, x0=(0.0, 1.0, 1.0)),
                             output_dt=2 * np.pi / W / 200)
    np.testing.assert_allclose(tr.e[:, 0], 0.5 * (1 - np.cos(W * tr.t)), atol=1e-12)
    assert tr.events <= 3 * nper + 2
    assert np.all(tr.x_h[:, 0] >= -1e-12) and np.all(tr.x_h[:, 0] <= k * tr.e[:, 0] + 1e-12)


def test_mems_pulse_is_not_zeno(mems_plant, paper_controller):
    """The paper's 0.2 s pulse run. Regression: at t = 0.1 the state has decayed to ~1e-37 while the
    pulse edge drives de/dt to 1e-3: e crosses zero 1e-33 s later, below the time resolution
    (the look-ahead must treat e as zero there instead of switching back and forth)."""
    tr = simulate_continuous(mems_plant.ss, paper_controller, Scenario(kind="pulse", duration_s=0.2),
                             output_dt=1 / 80000)
    assert not tr.diverged and tr.t.size == 16001 and 10 < tr.events < 10000
    k = np.asarray(paper_controller.k_h)
    assert np.all(tr.x_h * (k * tr.e - tr.x_h) >= -1e-12 * np.max((k * tr.e) ** 2))


@pytest.mark.parametrize("kind", ["sine", "chirp"])
def test_smooth_inputs_run_and_keep_the_sector(kind, mems_plant, paper_controller):
    sc = Scenario(kind=kind, duration_s=0.004, frequency_hz=3000.0, f1_hz=4000.0, amplitude=0.1)
    tr = simulate_continuous(mems_plant.ss, paper_controller, sc, output_dt=1e-6)
    np.testing.assert_allclose(tr.w, sc.input_at(tr.t, 2), atol=1e-9 * 0.1)
    k = np.asarray(paper_controller.k_h)
    assert np.all(tr.x_h * (k * tr.e - tr.x_h) >= -1e-12 * np.max((k * tr.e) ** 2))
    assert tr.events > 4


def check_modes(ss, ctrl, tr):
    """Every gain-mode sample satisfies F2 (x_h = k e, omega e^2 >= k e de/dt): no missed exit."""
    k, om = np.asarray(ctrl.k_h), np.asarray(ctrl.omega_h)
    de = (tr.x @ ss.A.T + tr.u @ ss.B.T) @ ss.C.T          # de/dt = C (A x + B u), D = 0
    g = tr.mode == MODE_GAIN
    scale_e = np.max(np.abs(tr.e), axis=0)
    assert np.all(np.abs(tr.x_h - k * tr.e)[g] <= 1e-9 * (k * scale_e)[np.nonzero(g)[1]])
    g2 = np.sign(tr.e) * (om * tr.e - k * de)
    scale = om * scale_e + k * np.max(np.abs(de), axis=0)
    assert np.all(g2[g] >= -1e-9 * scale[np.nonzero(g)[1]])


def test_dissipation_slack_only_at_switches():
    """The sampled supply check is exact away from switches (see higs_dissipation)."""
    w = 2 * np.pi * 10
    ss, _ = modal([w], [0.01], [[1.0]])
    k = 0.6 * w * w
    ctrl = Controller("higs", (k,), (k * w / 2,))
    tr = simulate_continuous(ss, ctrl, Scenario(kind="initial", duration_s=0.5, x0=(1.0, 0.0)), output_dt=1e-4)
    d = higs_dissipation(tr.t, tr.e, tr.x_h, ctrl)[:, 0]
    bad = set(np.nonzero(d > 1e-12 * np.max(tr.x_h ** 2 / k))[0])
    sw = np.nonzero(np.diff(tr.mode[:, 0]))[0]
    assert bad <= set(sw) | set(sw + 1) | set(sw - 1)
    check_modes(ss, ctrl, tr)



@settings(max_examples=12, deadline=None)
@given(f=st.tuples(st.floats(5, 50), st.floats(5, 50)),
       zeta=st.tuples(st.floats(0.002, 0.1), st.floats(0.002, 0.1)),
       phi=st.lists(st.floats(-1, 1), min_size=4, max_size=4),
       kf=st.tuples(st.floats(0.05, 0.95), st.floats(0.05, 0.95)),
       rw=st.tuples(st.floats(0.05, 20), st.floats(0.05, 20)), seed=st.integers(0, 1000))
# regression: decoupled loop whose channel 0 decays to |e| ~ 1e-10 (below the 10x arming margin of
# the block-scaled round-off tolerance): its zero crossing must still end gain mode at e = 0
@example(f=(39.0, 5.0), zeta=(0.0625, 0.03125), phi=[1.0, 0.0, 0.0, 0.0], kf=(0.5, 0.5),
         rw=(1.0, 0.0625), seed=0)
def test_random_multi_higs_loops_keep_every_invariant(f, zeta, phi, kf, rw, seed):
    P = np.array(phi).reshape(2, 2) + np.eye(2) * 1.5        # well conditioned mode shapes
    ss, Y = modal(2 * np.pi * np.array(f), zeta, P)
    G0 = ss.C @ Y @ ss.C.T
    k = np.array(kf) / np.max(np.linalg.eigvalsh(G0))
    om = np.array(rw) * k * 2 * np.pi * min(f)
    ctrl = Controller("multi_higs", tuple(k), tuple(om))
    x0 = np.random.default_rng(seed).normal(size=4) * np.repeat([1.0, 2 * np.pi * max(f)], 2)[[0, 2, 1, 3]]
    dur = 10 / min(f)
    tr = simulate_continuous(ss, ctrl, Scenario(kind="initial", duration_s=dur, x0=tuple(x0)),
                             output_dt=1 / (40 * max(f)))
    W = closed_loop_storage(ss, ctrl, Y, tr.x, tr.x_h)
    assert np.max(np.diff(W)) <= 1e-9 * W[0]
    xh, ke = tr.x_h, k * tr.e
    assert np.all(xh * (ke - xh) >= -1e-12 * np.max(ke ** 2))
    check_modes(ss, ctrl, tr)
    assert tr.events < 20 * 4 * 10 * max(f) / min(f) + 50   # a few switches per period, no Zeno


def test_simultaneous_switches_in_two_channels_match_the_siso_loop():
    """Two identical decoupled channels switch at the same instants: each must equal the SISO run."""
    w = 2 * np.pi * 10
    k = 0.6 * w * w
    ss1, _ = modal([w], [0.01], [[1.0]])
    ss2, _ = modal([w, w], [0.01, 0.01], np.eye(2))
    t1 = simulate_continuous(ss1, Controller("higs", (k,), (k * w / 2,)),
                             Scenario(kind="initial", duration_s=0.5, x0=(1.0, 0.0)), output_dt=1e-4)
    t2 = simulate_continuous(ss2, Controller("multi_higs", (k, k), (k * w / 2,) * 2),
                             Scenario(kind="initial", duration_s=0.5, x0=(1.0, 0.0, 1.0, 0.0)), output_dt=1e-4)
    assert t2.events == t1.events > 5              # events count switching instants
    for j in range(2):
        np.testing.assert_allclose(t2.y[:, j], t1.y[:, 0], atol=1e-12)
        np.testing.assert_array_equal(t2.mode[:, j], t1.mode[:, 0])


def test_runaway_event_count_is_a_clear_negative_result():
    from higs_cli.errors import NegativeResult

    W = 2 * np.pi * 1000
    with pytest.raises(NegativeResult, match=r"possible Zeno behaviour at t=0\.00[0-9]+ s: more than 20"):
        simulate_continuous(oscillator(W, 0.0), Controller("higs", (0.8,), (0.8 * W,)),
                            Scenario(kind="initial", duration_s=0.05, x0=(0.0, 1e-3, 0.0)), max_events=20)
