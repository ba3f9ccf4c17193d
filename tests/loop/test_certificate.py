"""The loop certificate against closed forms, the MEMS numbers and independent dense sweeps.

Independent references: closed forms of 1/(s^2 + 0.02 s + 1) and its variants, the gain-mode
eigenvalues of A + B K C (necessity), 1/lambda_max(sym G(0)) computed here from the matrices, and
dense sweeps of He Z by the oracle of tests/loop/oracle.py (its own frequency response code).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from higs_cli.controller import Controller
from higs_cli.errors import InputError
from higs_cli.io.files import load_plant
from higs_cli.loop import certify_loop
from higs_cli.loop.continuous import certify_continuous, multipliers_spr
from higs_cli.loop.multipliers import _search_mimo
from higs_cli.loop.problem import loop_data
from higs_cli.loop.spr import decide
from higs_cli.plant import FrequencyData, Plant, StateSpace
from tests.loop.oracle import certificate_definite, he_z_min_eig


def _siso(num_velocity: bool = False, sign: float = 1.0) -> StateSpace:
    A = np.array([[0.0, 1.0], [-1.0, -0.02]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[0.0, sign]]) if num_velocity else np.array([[sign, 0.0]])
    return StateSpace(A, B, C, np.zeros((1, 1)))


def _plant(ss: StateSpace, name: str = "test") -> Plant:
    return Plant(name=name, ss=ss)


def _ctrl(k) -> Controller:
    k = tuple(float(v) for v in np.atleast_1d(k))
    return Controller("higs" if len(k) == 1 else "multi_higs", k, tuple(1.0 for _ in k))


def _rechecked(res, ss) -> bool:
    """The published certificate passed its plant-coordinates re-check (JSON margin present, negative
    decrease, positive positivity) and the independent 40-digit Cholesky of both LMIs."""
    pc = res.to_dict()["plant_coordinates"]
    return (pc is not None and pc["passed"] and pc["decrease_max_eig"] < 0 < pc["positivity_min_eig"]
            and certificate_definite(res, ss) == (True, True))


def _dense(A):
    """A dense log grid over the plant's span, independent of the package's grids."""
    mags = np.abs(np.linalg.eigvals(A))
    return np.logspace(np.log10(mags.min()) - 3, np.log10(mags.max()) + 3, 200_001)


@pytest.mark.parametrize("k, ok", [(0.99, True), (1.01, False)])
def test_position_output_certified_below_one(k, ok):
    res = certify_loop(_plant(_siso()), _ctrl(k), engine="continuous", gain_range=False)
    assert (res.verdict == "certified") is ok
    if ok:  # the returned multipliers pass an independent dense sweep, both ends included
        ss = _siso()
        assert _rechecked(res, ss)
        lam = he_z_min_eig(ss.A, ss.B, ss.C, [k], res.tau, res.nu, np.append(_dense(ss.A), [0.0, np.inf]))
        assert lam.min() > 0


@pytest.mark.parametrize("velocity, sign", [(True, 1.0), (False, -1.0)])
def test_velocity_and_sign_flip_not_certified(velocity, sign):
    """Closed form: Re G + q w Im G >= 1/k = 2 somewhere for every q >= 0.
    Velocity: at w = 1, G = 1/0.02 j / j... Re G = 50 and w Im G = 0 whatever q.
    Sign flip: at w* with w*^2 - 0.02 w* - 1 = 0, Re G + q w Im G = 25 (1 + q w*) / w* >= 25 / w*."""
    k = 0.5
    ss = _siso(velocity, sign)
    q = np.concatenate([[0.0], np.logspace(-6, 6, 121)])
    if velocity:
        G = 1j / (1 - 1 + 0.02j)
        vals = G.real + q * 1.0 * G.imag
        assert np.allclose(vals, 50.0)
    else:
        w = (0.02 + np.sqrt(0.02 ** 2 + 4)) / 2
        G = -1.0 / (1 - w ** 2 + 0.02j * w)
        vals = G.real + q * w * G.imag
        assert np.allclose(vals, 25 * (1 + q * w) / w, rtol=1e-9)
    assert np.all(vals >= 1 / k)
    res = certify_loop(_plant(ss), _ctrl(k), engine="continuous", gain_range=False)
    assert res.verdict == "not_certified"


def test_circle_criterion_closed_form():
    """nu = 0, tau = 1: min He Z = 1 - k max Re G, max Re G = 1/(0.02 (2 - 0.02)) = 25.2525..."""
    d = loop_data(_siso())
    re_max = 1.0 / (0.02 * (2 - 0.02))
    for frac, ok in ((0.99, True), (1.01, False)):
        k = np.array([frac / re_max])
        dec = decide(d, k, np.array([1.0]), np.array([0.0]))
        assert dec.spr is ok
        assert dec.margin == pytest.approx(1 - k[0] * re_max, rel=1e-6)
        w_peak = np.sqrt(1 - 0.02)  # 1 - w^2 = 0.02
        assert dec.at_omega_hat * d.w0 == pytest.approx(w_peak, rel=1e-4)


def test_mems_paper_controller_certified_continuous(mems_plant, paper_controller):
    res = certify_loop(mems_plant, paper_controller, engine="continuous")
    assert res.verdict == "certified"
    assert all(c.passed for c in res.checks)
    assert res.decrease_max_eig < 0 < res.P_min_eig
    assert _rechecked(res, mems_plant.ss)
    ss = mems_plant.ss  # independent dense sweep of He Z with the reported multipliers
    w = np.append(_dense(ss.A), [0.0, np.inf])
    assert he_z_min_eig(ss.A, ss.B, ss.C, paper_controller.k_h, res.tau, res.nu, w).min() > 0
    # the paper's K_h is about 0.6 of the common-gain bound: 1.2 x K_h is still certified
    assert res.certified_gain_scale > 1.2


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_mems_paper_controller_certified_sampled(mems_plant, paper_controller, delay):
    from higs_cli.plant import Implementation

    res = certify_loop(mems_plant, paper_controller, engine="discrete",
                       implementation=Implementation(delay_samples=delay), gain_range=False)
    assert res.verdict == "certified", res.reason
    assert res.delay_samples == delay and res.sample_rate_hz == 80000
    assert res.decrease_max_eig < 0 < res.P_min_eig
    assert _rechecked(res, mems_plant.ss)


@pytest.mark.parametrize("engine", ["continuous", "discrete"])
def test_mems_common_gain_above_bound_not_certified(mems_plant, paper_controller, engine):
    """k_h = 1.2 I: the gain-mode loop A + B K C is unstable (necessity side), so no certificate."""
    ss = mems_plant.ss
    K = 1.2 * np.eye(2)
    assert np.max(np.linalg.eigvals(ss.A + ss.B @ K @ ss.C).real) > 0
    ctrl = dataclasses.replace(paper_controller, k_h=(1.2, 1.2))
    res = certify_loop(mems_plant, ctrl, engine=engine)
    assert res.verdict == "not_certified"
    # the certified common-gain bound along K = k I lies within 1 % below 1/lambda_max(sym G0)
    G0 = -ss.C @ np.linalg.solve(ss.A, ss.B)
    bound = 1.0 / np.max(np.linalg.eigvalsh(0.5 * (G0 + G0.T)))
    assert bound == pytest.approx(0.96996, abs=5e-6)
    kc = 1.2 * res.certified_gain_scale
    assert 0.99 * bound <= kc < bound


@pytest.mark.parametrize("name", ["spillover_hf", "noncollocated_chain2"])
def test_certified_gain_range_confirmed_by_dense_sweep(name):
    p = load_plant(name)
    ss = p.ss
    G0 = float(-(ss.C @ np.linalg.solve(ss.A, ss.B))[0, 0])
    k = 0.5 / abs(G0)
    res = certify_loop(p, _ctrl(k), engine="continuous")
    c = res.certified_gain_scale
    assert c is not None and c > 0
    # at the certified end of the range the certificate holds, and its multipliers survive a dense sweep
    end = certify_loop(p, _ctrl(c * k), engine="continuous", gain_range=False)
    assert end.verdict == "certified" and _rechecked(end, ss)
    assert res.verdict != "certified" or _rechecked(res, ss)
    lam = he_z_min_eig(ss.A, ss.B, ss.C, [c * k], end.tau, end.nu, np.append(_dense(ss.A), [0.0, np.inf]))
    assert lam.min() > 0
    # and the range stops below the gain-mode instability
    assert c < res.gain_mode_limit_scale


def test_large_modal_grid_alone_is_refuted_at_099_of_ni_bound():
    """A grid's multipliers are not a certificate: at 0.99 of the NI bound the dense check must decide."""
    p = load_plant("large_modal_4x4")
    d = loop_data(p.ss)
    G0s = 0.5 * (d.G0 + d.G0.T)
    k = np.full(4, 0.99 / np.max(np.linalg.eigvalsh(G0s)))
    coarse = np.logspace(np.log10(np.abs(d.poles_hat).min()) - 1, 1, 25)  # a grid that misses the modes
    g = _search_mimo(d, k, coarse, 1e5)  # the solver finds multipliers that are positive on that grid
    assert g.t_grid > 0
    # Which grid-optimal multipliers the solver returns depends on the CPU's BLAS (on AVX2 they happen
    # to survive the dense sweep), so the refuted case is fixed numbers: the grid optimum of one
    # machine, rounded. The oracle shows them positive on the grid (0, inf included) and negative
    # in between, both by about 3e-4, far above any round-off
    tau = np.array([0.03, 0.029, 0.023, 0.028])
    nu_hat = np.array([49024.317, 49507.095, 47615.47, 49378.393])
    ss = p.ss
    on_grid = he_z_min_eig(ss.A, ss.B, ss.C, k, tau, nu_hat / d.w0, np.append(coarse * d.w0, [0.0, np.inf]))
    lam = he_z_min_eig(ss.A, ss.B, ss.C, k, tau, nu_hat / d.w0, _dense(ss.A)[::10])
    assert on_grid.min() > 1e-4 and lam.min() < -1e-4  # the grid "certifies", the dense sweep refutes
    assert not decide(d, k, tau, nu_hat).spr  # and so does the exact test
    out = multipliers_spr(d, k, coarse)  # cutting planes from that grid end with verified multipliers
    if out.spr_ok:
        lam = he_z_min_eig(ss.A, ss.B, ss.C, k, out.grid.tau, out.grid.nu_hat / d.w0, _dense(ss.A)[::10])
        assert lam.min() > 0


def test_bad_inputs_one_line_reasons(mems_plant, paper_controller):
    with pytest.raises(InputError, match="controller.k_h"):
        certify_loop(mems_plant, dataclasses.replace(paper_controller, k_h=(0.5,)))
    ss = _siso()
    with pytest.raises(InputError, match="state_space.D"):
        certify_loop(_plant(StateSpace(ss.A, ss.B, ss.C, np.array([[0.1]]))), _ctrl(0.5))
    integ = StateSpace(np.array([[0.0, 1.0], [0.0, -1.0]]), ss.B, np.array([[1.0, 0.0]]), np.zeros((1, 1)))
    with pytest.raises(InputError, match="pole at the origin"):
        certify_loop(_plant(integ), _ctrl(0.5))


def test_frd_only_is_at_most_certified_on_measured_band():
    from higs_cli.lti import freqresp

    ss = _siso()
    w = np.logspace(-1, 1, 300)
    frd = FrequencyData(w, freqresp(ss, w))
    res = certify_loop(Plant(name="frd", frd=frd), _ctrl(0.5))
    assert res.verdict == "certified_on_measured_band"
    flipped = FrequencyData(w, freqresp(_siso(sign=-1.0), w))  # fails near w = 1 for every q (closed form above)
    res = certify_loop(Plant(name="frd", frd=flipped), _ctrl(0.5))
    assert res.verdict == "not_certified"


def test_not_hurwitz_is_not_certified():
    ss = StateSpace(np.array([[0.0, 1.0], [-1.0, 0.0]]), np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]),
                    np.zeros((1, 1)))
    res = certify_loop(_plant(ss), _ctrl(0.5), engine="continuous")
    assert res.verdict == "not_certified" and "Hurwitz" in res.reason


def test_solver_failure_is_never_read_as_infeasible():
    """The SISO search is exact (no solver status); a plant whose good q spans decades is found."""
    A = np.diag([-1.0, -2.0])
    A = np.array([[0, 1, 0, 0], [-0.101 ** 2, -2 * 2e-3 * 0.101, 0, 0], [0, 0, 0, 1], [0, 0, -77.4 ** 2, -2 * 0.05 * 77.4]])
    B = np.array([[0.0], [1.0], [0.0], [1.0]])
    C = np.array([[1.0, 0.0, 20.0, 0.0]])
    ss = StateSpace(A, B, C, np.zeros((1, 1)))
    G0 = float(-(C @ np.linalg.solve(A, B))[0, 0])
    d = loop_data(ss)
    out = certify_continuous(d, np.array([0.8 / G0]))
    assert out.grid.status == "exact"
    assert out.certified
    assert _rechecked(certify_loop(_plant(ss), _ctrl(0.8 / G0), engine="continuous", gain_range=False), ss)


def test_exact_zero_cb_does_not_cap_q():
    """CB = 0 exactly (position output) but ~1e-19 after the change of coordinates: that round-off must
    not become an upper bound on q (a false negative found by the second-method check, case 54)."""
    A = np.array([[0.0, 1.0, 0.0, 0.0], [-1233.1584330070414, -0.43250397769134363, 0.0, 0.0],
                  [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, -2.4416234701630803, -0.20484304399052575]])
    B = np.array([[0.0], [1.0], [0.0], [1.0]])
    C = np.array([[497.4809342231116, 0.0, 0.9634636314271641, 0.0]])
    ss = StateSpace(A, B, C, np.zeros((1, 1)))
    k = 1.215508804163423
    assert (C @ B)[0, 0] == 0.0
    res = certify_loop(_plant(ss), _ctrl(k), engine="continuous", gain_range=False)
    assert res.verdict == "certified", res.reason
    assert _rechecked(res, ss)
    lam = he_z_min_eig(A, B, C, [k], res.tau, res.nu, np.append(_dense(A), [0.0, np.inf]))
    assert lam.min() > 0
