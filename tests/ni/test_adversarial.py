"""Adversarial cases for ``certify``: each verdict is compared with an independent oracle.

Oracles: closed-form transfer functions (modal sums, first-order terms), a dense log-frequency
sweep of lambda_min(j(G - G^*)) computed by plain dense solves in the plant's own coordinates
(and with mpmath at 40 digits where round-off matters), residues of imaginary-axis poles in
closed form, and physics (collocated force/position modes are NI).
"""

from __future__ import annotations

import mpmath as mp
import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from higs_cli.lti.models import modal_plant, random_collocated_modal
from higs_cli.ni import certify
from higs_cli.plant import FrequencyData, Plant, Precision, StateSpace
from tests.conftest import PLANTS

NI_OK = ("strictly_ni", "ni")


def P(ss: StateSpace, name: str = "adv", precision: Precision | None = None) -> Plant:
    return Plant(name=name, ss=ss, precision=precision, source_file=f"{name}.yaml")


def SS(A, B, C, D=None) -> StateSpace:
    A, B, C = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C))
    D = np.zeros((C.shape[0], B.shape[1])) if D is None else np.atleast_2d(np.asarray(D, float))
    return StateSpace(A, B, C, D)


# ----------------------------------------------------------------------------- oracles
def lam_min_dense(ss: StateSpace, w: float, dps: int | None = None) -> float:
    """lambda_min(j(G - G^*)) at one frequency: a dense solve (numpy, or mpmath with dps digits)."""
    n = ss.n_states
    if dps is None:
        G = ss.C @ np.linalg.solve(1j * w * np.eye(n) - ss.A, ss.B) + ss.D
    else:
        with mp.workdps(dps):
            M = mp.mpc(0, w) * mp.eye(n) - mp.matrix(ss.A.tolist())
            Cm = mp.matrix(ss.C.tolist())
            G = np.empty((ss.n_outputs, ss.n_inputs), complex)
            for j in range(ss.n_inputs):
                x = mp.lu_solve(M, mp.matrix(ss.B[:, j].tolist()))
                g = Cm * x
                G[:, j] = [complex(g[i]) for i in range(ss.n_outputs)]
            G = G + ss.D
    H = 1j * (G - G.conj().T)
    return float(np.linalg.eigvalsh(0.5 * (H + H.conj().T))[0])


def dense_sweep(ss: StateSpace, per_decade: int = 60, dps: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """lambda_min on a log grid 1e-3 min|pole| .. 1e3 max|pole|, refined around every damped pole."""
    lam = np.linalg.eigvals(ss.A)
    mags = np.abs(lam)[np.abs(lam) > 0]
    lo, hi = 1e-3 * mags.min(), 1e3 * mags.max()
    pts = [np.logspace(np.log10(lo), np.log10(hi), int(per_decade * np.log10(hi / lo)))]
    for l in lam:
        if l.imag > 0 and l.real < 0:
            z = -l.real / abs(l)
            pts.append(l.imag * (1 + z * np.linspace(-10, 10, 41)))
    w = np.unique(np.concatenate(pts))
    w = w[w > 0]
    for l in lam:  # never on an undamped pole
        if l.imag > 0 and l.real == 0:
            w = w[np.abs(w - l.imag) > 1e-6 * l.imag]
    return w, np.array([lam_min_dense(ss, x, dps) for x in w])


def beam_pair(sign: float = 1.0) -> tuple[StateSpace, StateSpace]:
    """A 2x2 three-mode collocated plant and the same plant with mode 2 of output 2 flipped."""
    pin = np.array([[1.0, 0.5, 0.3], [0.2, 1.0, -0.4]])
    pout = pin.copy()
    pout[1, 1] = -1.0
    return (modal_plant([10, 100, 1000], [0.01, 0.02, 0.01], pin),
            modal_plant([10, 100, 1000], [0.01, 0.02, 0.01], pin, pout))


# ------------------------------------------------------- lightly damped, decades apart
def test_six_decades_zeta_1e5_is_ni_not_unstable():
    """Regression: eps ||A|| (||A|| = 1e12 in (q, dq) coordinates) called the zeta = 1e-5 low modes
    'on the axis', then 'not semisimple': an NI plant came out not_ni (unstable)."""
    om = np.logspace(0, 6, 7)
    for phi in (np.ones((1, 7)), np.random.default_rng(0).normal(size=(2, 7))):
        ss = modal_plant(om, np.full(7, 1e-5), phi)
        r = certify(P(ss))
        assert r.verdict in NI_OK, r.summary
        assert r.check("stable").passed and not r.violation_bands
        # oracle: every mode is damped (Re = -zeta w), collocated modal sum has -Im G > 0
        s = 1j * np.logspace(-3, 9, 3000)
        G = sum(np.outer(phi[:, i], phi[:, i])[None] / (s ** 2 + 2e-5 * w * s + w * w)[:, None, None]
                for i, w in enumerate(om))
        H = 1j * (G - np.conj(np.swapaxes(G, 1, 2)))
        assert np.all(np.linalg.eigvalsh(0.5 * (H + np.conj(np.swapaxes(H, 1, 2))))[:, 0] > -1e-30)


def test_six_decades_zeta_1e5_strictly():
    """Every mode damped with a positive residue (collocated modal form): strictly NI in closed form.
    Above the top mode lambda_min ~ 2 zeta w_max / w^3 falls far below the normwise round-off floor
    of G(jw); the componentwise, a posteriori bounded evaluation in the given coordinates decides it
    (this used to be a known limitation, verdict 'ni')."""
    ss = modal_plant(np.logspace(0, 6, 7), np.full(7, 1e-5), np.ones((1, 7)))
    assert certify(P(ss)).verdict == "strictly_ni"


def test_hidden_wrong_sign_mode_between_strong_modes():
    ss = modal_plant([100, 1000, 1e4], [1e-5] * 3, np.ones((1, 3)))
    C = ss.C.copy()
    C[0, 2] = -1e-6  # the 1000 rad/s mode, 1e-6 of the others and of opposite sign
    bad = SS(ss.A, ss.B, C)
    r = certify(P(bad))
    assert r.verdict == "not_ni"
    w, lam = dense_sweep(bad, per_decade=40)
    w_or = w[np.argmin(lam)]
    assert lam.min() < 0 and abs(w_or / 1000 - 1) < 1e-3
    assert any(b.lo_rad_s <= 1000 <= (b.hi_rad_s or np.inf) for b in r.violation_bands)


# ---------------------------------------------------------------- lossless modes
def _lossless_close(flip: bool) -> StateSpace:
    pin = np.array([[1.0, 1.0, 1.0]])
    pout = np.array([[1.0, -0.1 if flip else 1.0, 1.0]])
    return modal_plant([1.0, 1.05, 1e6], [0.0, 0.0, 0.0], pin, pout)


def test_lossless_modes_5_percent_apart_next_to_a_far_mode():
    """Regression: poles within 1e-7 max|lambda| (0.1 rad/s here) were lumped as one repeated
    pole: two distinct lossless modes became 'not semisimple' (unstable) and their residues summed."""
    r = certify(P(_lossless_close(False)))
    assert r.verdict == "ni", r.summary
    r = certify(P(_lossless_close(True)))
    assert r.verdict == "not_ni"
    # oracle: the residue of 1/(s^2 + w^2) * c at s = j w is c / (2 j w): j R = c / (2 w) < 0 for c = -0.1
    assert r.check("stable").passed
    assert not r.check("imaginary-axis poles: j * residue >= 0").passed


@pytest.mark.parametrize("a,expected", [(0.05, "ni"), (0.15, "not_ni")])
def test_gyroscopic_lossless_mimo(a, expected):
    """G = (I + s S) / (s^2 + w^2), S = [[0, a], [-a, 0]]: G - G^* = 0 off the poles, the residue
    j R = (I + j w S) / (2 w) has eigenvalues (1 +- a w) / (2 w): NI iff a w <= 1."""
    w = 10.0
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-w * w * np.eye(2), np.zeros((2, 2))]])
    B = np.vstack([np.zeros((2, 2)), np.eye(2)])
    C = np.hstack([np.eye(2), np.array([[0, a], [-a, 0]])])
    assert ("ni" if a * w <= 1 else "not_ni") == expected
    assert certify(P(SS(A, B, C))).verdict == expected


# ---------------------------------------------------------------- poles at the origin
def _rigid_plus_mode(sign: float, zeta: float) -> StateSpace:
    """sign / s^2 + 1 / (s^2 + 2 zeta w s + w^2), w = 1e6, in (q, dq/dt) coordinates (||A|| = 1e12)."""
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    A[3, 2], A[3, 3] = -1e12, -2 * zeta * 1e6
    return SS(A, [[0], [1], [0], [1]], [[sign, 0, 1, 0]])


def test_rigid_body_with_lossless_high_mode():
    """Regression: a rank test of A^2 with tolerance eps ||A||^2 misjudged the origin block."""
    assert certify(P(_rigid_plus_mode(1.0, 0.0))).verdict == "ni"
    assert certify(P(_rigid_plus_mode(1.0, 1e-3))).verdict == "ni"
    r = certify(P(_rigid_plus_mode(-1.0, 1e-3)))  # lim s^2 G = -1 < 0 (oracle: closed form)
    assert r.verdict == "not_ni"
    assert not r.check("origin: lim s^2 G(s) >= 0").passed


def test_small_real_pole_is_not_taken_for_an_origin_pole():
    """1/(s + 0.1) + 1/(s^2 + 2e4 s + 1e12): -Im G > 0 for every w (both terms), A Hurwitz."""
    A = np.zeros((3, 3))
    A[0, 0], A[1, 2], A[2, 1], A[2, 2] = -0.1, 1.0, -1e12, -2e4
    ss = SS(A, [[1], [0], [1]], [[1, 1, 0]])
    r = certify(P(ss))
    assert r.verdict == "strictly_ni", r.summary
    w = np.logspace(-4, 9, 500)
    s = 1j * w
    assert np.all(-(1 / (s + 0.1) + 1 / (s * s + 2e4 * s + 1e12)).imag > 0)


@pytest.mark.parametrize("sign,expected", [(1.0, "ni"), (-1.0, "not_ni")])
def test_single_integrator(sign, expected):
    """Regression: G = 1/s crashed (OverflowError in the LMI scaling, A^T C^T = 0).
    Oracle: j(G - G^*) = 2 sign / w."""
    r = certify(P(SS([[0.0]], [[1.0]], [[sign]])))
    assert r.verdict == expected
    assert np.sign(lam_min_dense(SS([[0.0]], [[1.0]], [[sign]]), 3.0)) == sign
    if expected == "ni":
        assert r.certificate is not None and r.certificate.verified


# ---------------------------------------------------------------- static gains, Jordan blocks
@pytest.mark.parametrize("D,expected", [([[0.0]], "ni"), ([[1.0, 2.0], [2.0, -1.0]], "ni"),
                                        ([[1.0, 2.0], [1.0, -1.0]], "not_ni")])
def test_static_gain_without_states(D, expected):
    """Regression: n = 0 crashed. Oracle: j(D - D^T) = 0 iff D symmetric."""
    D = np.asarray(D, float)
    m = D.shape[0]
    r = certify(P(StateSpace(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((m, 0)), D)))
    assert r.verdict == expected
    herm = np.linalg.eigvalsh(0.5 * (1j * (D - D.T) + (1j * (D - D.T)).conj().T))
    assert (herm.min() >= 0) == (expected == "ni")
    if expected == "ni":
        np.testing.assert_array_equal(r.dc_gain, D)


def test_jordan_blocks():
    """1/(s + 1)^2 (defective A): -Im G = 2w / (1 + w^2)^2 > 0, strictly NI.
    1/(s^2 + 1)^2: a double pole on the imaginary axis, not NI."""
    assert certify(P(SS([[-1, 1], [0, -1]], [[0], [1]], [[1, 0]]))).verdict == "strictly_ni"
    A = np.array([[0, 1, 0, 0], [-1, 0, 1, 0], [0, 0, 0, 1], [0, 0, -1, 0]], float)
    r = certify(P(SS(A, [[0], [0], [0], [1]], [[1, 0, 0, 0]])))
    assert r.verdict == "not_ni" and not r.check("stable").passed


# ---------------------------------------------------------------- bad scaling
def test_power_of_two_diagonal_scaling_changes_nothing():
    """An exact similarity (powers of 2, condition number 2^40 ~ 1e12): same G(s), same verdict."""
    d = 2.0 ** np.array([0, 27, -13, 5, 20, -6])
    for ss, expected in zip(beam_pair(), ("strictly_ni", "not_ni")):
        sc = SS(ss.A * d[None, :] / d[:, None], ss.B / d[:, None], ss.C * d[None, :])
        r = certify(P(sc))
        assert r.verdict == expected, r.summary
        w, lam = dense_sweep(ss, per_decade=20)
        assert (lam.min() < 0) == (expected == "not_ni")
        if expected == "strictly_ni":
            assert r.check("minimal").passed and r.certificate is not None and r.certificate.verified


def _eps_radius_mp(ss: StateSpace, w: float) -> float:
    """First-order radius of lambda_min(j(G - G*)) at w when every entry moves by eps of its magnitude,
    2 || eps (|C||X| + |Z||A||X| + |Z||B|) ||_2 with X, Z from 40-digit solves (the test's own code)."""
    n = ss.n_states
    with mp.workdps(40):
        Mi = mp.inverse(mp.mpc(0, w) * mp.eye(n) - mp.matrix(ss.A.tolist()))
        X = Mi * mp.matrix(ss.B.tolist())
        Z = mp.matrix(ss.C.tolist()) * Mi
        aX = np.array([[abs(complex(X[i, j])) for j in range(ss.n_inputs)] for i in range(n)])
        aZ = np.array([[abs(complex(Z[i, j])) for j in range(n)] for i in range(ss.n_outputs)])
    e = np.finfo(float).eps
    return 2 * e * float(np.linalg.norm(np.abs(ss.C) @ aX + aZ @ np.abs(ss.A) @ aX + aZ @ np.abs(ss.B), 2))


def test_realization_ruined_by_a_cond_1e8_similarity_gives_a_verdict_not_a_crash():
    """Regression: LU found A exactly singular while eig saw no zero pole: LinAlgError. The verdict
    is pinned to ``undecided`` (it was ``not_ni`` on one BLAS and ``undecided`` on another). Oracle,
    at 40-60 digits on the floats as given: lambda_min < 0 (so not ``ni``), but a move of every entry
    by eps of its magnitude can shift it by more than 4x that (no witness, so not ``not_ni``), and a
    one-ulp move of A shifts the exact poles by more than 1e-3 of their size (the data do not fix them)."""
    rng = np.random.default_rng(1)
    base = beam_pair()[0]
    U, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    V, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    T = U @ np.diag(np.logspace(0, 8, 6)) @ V
    Ti = np.linalg.inv(T)
    ss = SS(Ti @ base.A @ T, Ti @ base.B, base.C @ T)
    for w in (0.1, 3.0, 25.0, 100.0, 1e3):
        lam = lam_min_dense(ss, w, dps=40)
        assert lam < 0 and _eps_radius_mp(ss, w) > 4 * abs(lam)
    with mp.workdps(60):
        moved = ss.A * (1 + np.finfo(float).eps * np.random.default_rng(0).choice([-1.0, 1.0], size=ss.A.shape))
        exact, other = ([complex(z) for z in mp.eig(mp.matrix(M.tolist()), left=False, right=False)] for M in (ss.A, moved))
    key = lambda z: (z.real, z.imag)
    exact, other = sorted(exact, key=key), sorted(other, key=key)
    assert max(abs(a - b) / abs(a) for a, b in zip(exact, other)) > 1e-3
    r = certify(P(ss))
    assert r.verdict == "undecided", r.summary
    assert r.undecided and not r.violation_bands


@pytest.mark.parametrize("gain", [1e-12, 1e12])
def test_extreme_gains(gain):
    good, bad = beam_pair()
    assert certify(P(SS(good.A, good.B * gain, good.C))).verdict == "strictly_ni"
    r = certify(P(SS(bad.A, bad.B * gain, bad.C)))
    assert r.verdict == "not_ni"
    # oracle: lambda_min scales with the gain; the violation sits at the flipped 100 rad/s mode
    w, lam = dense_sweep(SS(bad.A, bad.B * gain, bad.C), per_decade=20)
    assert lam.min() < 0 and abs(w[np.argmin(lam)] / 100 - 1) < 0.05


# ---------------------------------------------------------------- tiny violations at a threshold
def _threshold_plant():
    """G = 1/(s^2 + 0.2 s + 1) - d/(s^2 + 10 s + 100): NI iff d <= d* = min_w ImG1(w)/ImH(w)."""
    def ratio(u):
        s = 1j * np.exp(u)
        return (1 / (s * s + 0.2 * s + 1)).imag / (1 / (s * s + 10 * s + 100)).imag

    u = np.log(np.logspace(-2, 3, 20001))
    k = int(np.argmin(ratio(u)))
    res = minimize_scalar(ratio, bounds=(u[k - 1], u[k + 1]), method="bounded", options={"xatol": 1e-13})
    g1 = modal_plant([1.0], [0.1], np.ones((1, 1)))
    h = modal_plant([10.0], [0.5], np.ones((1, 1)))
    A = np.block([[g1.A, np.zeros((2, 2))], [np.zeros((2, 2)), h.A]])
    return float(res.fun), float(np.exp(res.x)), A, np.vstack([g1.B, h.B]), g1.C, h.C


@pytest.mark.parametrize("fac", [1 - 1e-6, 1 + 1e-6, 1 + 1e-9, 1 + 1e-11])
def test_violation_of_relative_size_1e9(fac):
    """1 + 1e-11 is a regression: the violation (-1.4e-15, oracle at 50 digits below) is 5x under
    the double round-off floor estimate, and the plant was called NI; it is now re-decided in
    40-digit arithmetic."""
    d_star, w_star, A, B, c1, c2 = _threshold_plant()
    ss = SS(A, B, np.hstack([c1, -d_star * fac * c2]))
    r = certify(P(ss))
    if fac < 1:
        assert r.verdict == "strictly_ni"
        return
    assert r.verdict == "not_ni"
    assert lam_min_dense(ss, w_star, dps=50) < 0
    (b,) = r.violation_bands
    # oracle band edges: brentq on the closed form -2 Im G
    f = lambda w: -2 * (1 / ((1j * w) ** 2 + 0.2j * w + 1) - d_star * fac / ((1j * w) ** 2 + 10j * w + 100)).imag
    lo = brentq(f, w_star * 0.9, w_star, xtol=1e-14)
    hi = brentq(f, w_star, w_star * 1.1, xtol=1e-14)
    assert abs(b.lo_rad_s / lo - 1) < 1e-7 and abs(b.hi_rad_s / hi - 1) < 1e-7
    assert lo <= b.at_rad_s <= hi and b.worst < 0 and abs(b.worst / f(w_star) - 1) < 1e-2


# ---------------------------------------------------------------- precision
def _box(ss: StateSpace, d: float) -> Precision:
    return Precision(*(np.full(M.shape, d) for M in (ss.A, ss.B, ss.C, ss.D)), "uniform")


def test_big_violation_stays_not_ni_with_small_precision():
    bad = beam_pair()[1]
    w, lam = dense_sweep(bad, per_decade=20)
    assert lam.min() < -1e-3  # oracle: a violation far larger than any 1e-6 change can explain
    r = certify(P(bad, precision=_box(bad, 1e-6)))
    assert r.verdict == "not_ni" and r.nearby is None


def test_ni_plant_perturbed_within_precision():
    good = beam_pair()[0]
    B = good.B.copy()
    B[1, 1] -= 2e-3  # skews G(0) by ~2e-5: not NI as given
    pert = SS(good.A, B, good.C)
    assert certify(P(pert)).verdict == "not_ni"
    r = certify(P(pert, precision=_box(pert, 5e-3)))
    assert r.verdict == "ni_within_precision"
    assert np.max(np.abs(r.nearby.B - pert.B)) <= 5e-3 * (1 + 1e-9)
    w, lam = dense_sweep(r.nearby, per_decade=20)  # oracle on the plant that was found
    assert lam.min() > -1e-12 * np.max(np.abs(lam))


# ---------------------------------------------------------------- size, FRD
def test_44_state_mimo():
    rng = np.random.default_rng(1)
    big = random_collocated_modal(rng, 22, 4, zeta_range=(1e-4, 1e-2))
    assert certify(P(big)).verdict == "strictly_ni"
    C = big.C.copy()
    C[:, 10] *= -1  # mode 6 of every output flipped: that mode's residue becomes -phi phi^T
    bad = SS(big.A, big.B, C)
    r = certify(P(bad))
    assert r.verdict == "not_ni"
    w6 = np.sqrt(-big.A[11, 10])
    assert lam_min_dense(bad, w6) < 0
    assert any(b.lo_rad_s <= w6 <= (b.hi_rad_s or np.inf) for b in r.violation_bands)


def test_frd_spillover_band():
    good = beam_pair()[0]
    w = np.logspace(0, 4, 400)
    G = np.array([good.C @ np.linalg.solve(1j * x * np.eye(6) - good.A, good.B) for x in w])
    G[w > 2000] *= np.exp(-0.5j)  # phase lag of a delay / spillover above 2000 rad/s
    r = certify(Plant(name="frd", frd=FrequencyData(w, G)))
    assert r.verdict == "not_ni"
    (b,) = r.violation_bands
    lam = np.linalg.eigvalsh(0.5j * (G - np.conj(np.swapaxes(G, 1, 2))) * 2)[:, 0]
    first = w[np.argmax(lam < 0)]
    assert b.hi_rad_s == w[-1] and w[w < first][-1] <= b.lo_rad_s <= first


def test_skew_D_within_precision_is_explained():
    """Regression: the nearby search kept D fixed, so a D printed 1e-4 off symmetric (precision
    1e-3) stayed not_ni. Oracle: j(D - D^T) has eigenvalue -2e-4 at high frequency; the plant with
    D symmetrized is the collocated (physically NI) plant plus a symmetric D."""
    good = beam_pair()[0]
    D = np.array([[1.0, 1e-4], [-1e-4, 0.5]])
    pl = SS(good.A, good.B, good.C, D)
    assert lam_min_dense(pl, 1e6) < -1e-4
    r = certify(P(pl, precision=_box(pl, 1e-3)))
    assert r.verdict == "ni_within_precision"
    np.testing.assert_allclose(r.nearby.D, r.nearby.D.T)
    assert np.max(np.abs(r.nearby.D - D)) <= 1e-3 and r.nearby_distance <= 1.0
    w, lam = dense_sweep(r.nearby, per_decade=20)
    assert lam.min() > -1e-12 * np.max(np.abs(lam))
    # the same skew with a precision of D 20x smaller than the skew cannot be explained
    tight = Precision(np.full((6, 6), 1e-3), np.full((6, 2), 1e-3), np.full((2, 6), 1e-3), np.full((2, 2), 5e-6), "uniform")
    assert certify(P(pl, precision=tight)).verdict == "not_ni"


@pytest.mark.parametrize("zeta,res", [(1e-9, -1e-10), (1e-12, -1e-13), (1e-9, 1e-10)])
def test_near_cancelling_mode_in_a_band_1e_7_wide(zeta, res):
    """A mode at 50 rad/s with residue 1e-10 (near pole/zero cancellation) and zeta = 1e-9 between
    two strong modes: its sign decides NI inside a band ~1e-7 rad/s wide. Oracle: mpmath at 50 digits."""
    ss = modal_plant([10, 50, 200], [0.01, zeta, 0.01], np.ones((1, 3)), np.array([[1.0, res, 1.0]]))
    w0 = 50 * np.sqrt(1 - zeta ** 2)
    lam0 = lam_min_dense(ss, w0, dps=50)
    r = certify(P(ss))
    assert r.verdict == ("not_ni" if lam0 < 0 else "strictly_ni")
    if lam0 < 0:
        (b,) = r.violation_bands
        assert b.lo_rad_s < w0 < b.hi_rad_s and b.hi_rad_s - b.lo_rad_s < 1e3 * zeta * 50
        assert lam_min_dense(ss, b.lo_rad_s * (1 - 1e-3 * zeta), dps=50) > 0
        assert lam_min_dense(ss, b.hi_rad_s * (1 + 1e-3 * zeta), dps=50) > 0


@pytest.mark.parametrize("sign,expected", [(1.0, "ni"), (-1.0, "not_ni")])
def test_rigid_body_in_rotated_coordinates(sign, expected):
    """Regression: an orthogonal change of coordinates splits the origin Jordan block into
    +-1e-8 poles; det A != 0 was then 'passed' and LU crashed (LinAlgError). Oracle: the
    transfer function is sign/s^2 + 1/(s^2 + s + 100) (checked below at 40 digits)."""
    Q, _ = np.linalg.qr(np.random.default_rng(5).normal(size=(4, 4)))
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    A[3, 2], A[3, 3] = -100.0, -1.0
    B = np.array([[0.0], [1.0], [0.0], [1.0]])
    C = np.array([[sign, 0.0, 1.0, 0.0]])
    ss = SS(Q.T @ A @ Q, Q.T @ B, C @ Q)
    for w in (0.3, 7.0, 30.0):
        s = 1j * w
        g = sign / s ** 2 + 1 / (s * s + s + 100)
        assert abs(lam_min_dense(ss, w, dps=40) + 2 * g.imag) < 1e-9 * abs(g)
    r = certify(P(ss))
    assert r.verdict == expected
    assert not r.check("det A != 0").passed
    assert r.check("origin: lim s^2 G(s) >= 0").passed == (sign > 0)


def test_unstable_plant_with_positive_frequency_test():
    """G = 1/(s - 1): -2 Im G(jw) = 2w / (1 + w^2) > 0 for all w, but the pole +1 rules NI out."""
    ss = SS([[1.0]], [[1.0]], [[1.0]])
    assert all(lam_min_dense(ss, w) > 0 for w in np.logspace(-3, 3, 30))
    r = certify(P(ss))
    assert r.verdict == "not_ni" and not r.check("stable").passed and not r.violation_bands


def test_model_ni_but_measured_data_violate():
    """The verdict was strictly_ni (exit 0) for an NI model whose own measured data violate NI.
    Oracle: the data's lambda_min computed here is negative above 2000 rad/s."""
    good = beam_pair()[0]
    w = np.logspace(0, 4, 200)
    G = np.array([good.C @ np.linalg.solve(1j * x * np.eye(6) - good.A, good.B) for x in w])
    G[w > 2000] *= np.exp(-0.5j)
    lam = np.linalg.eigvalsh(1j * (G - np.conj(np.swapaxes(G, 1, 2))))[:, 0]
    assert lam[w > 2000].min() < 0 and lam[w < 2000].min() > 0
    r = certify(Plant(name="both", ss=good, frd=FrequencyData(w, G)))
    assert r.verdict == "not_ni"
    assert r.check("strictly NI (A Hurwitz, j(G - G*) > 0 on (0, inf))").passed  # the model itself
    assert not r.check("j(G - G*) >= 0 over the measured band (data)").passed
    assert any(b.source == "frd" and b.lo_rad_s > 1500 for b in r.violation_bands)


def test_lemma_built_plant_with_a_lightly_damped_pole_ten_decades_down():
    """Regression: a damped pole at 1.9e-5 rad/s (zeta 2.3e-4, the top pole at 6.9e5 rad/s) lies
    within the round-off tolerance of the axis; its complex residue (fine for a damped mode) was
    then rejected as a 'wrong-sign lossless mode'. Oracle: the plant is built from the NI lemma,
    B = -A Y C^T with Y > 0 and A Y + Y A^T = -2 R <= 0, checked here."""
    rng = np.random.default_rng(136)
    n, m = int(rng.integers(2, 9)), None
    m = int(rng.integers(1, min(n, 3) + 1))
    M = rng.normal(size=(n, n))
    Y = M @ M.T + 0.1 * np.eye(n)
    if rng.random() < 0.5:
        dd = np.diag(10 ** rng.uniform(-3, 3, n))
        Y = dd @ Y @ dd
    k = int(rng.integers(0, n + 1))
    L = rng.normal(size=(n, k))
    R = L @ L.T * 10 ** rng.uniform(-4, 0)
    S = rng.normal(size=(n, n))
    S = (S - S.T) * 10 ** rng.uniform(0, 3)
    A = (-R + S) @ np.linalg.inv(Y)
    C = rng.normal(size=(m, n))
    B = -A @ Y @ C.T
    D = rng.normal(size=(m, m))
    D = D + D.T if rng.random() < 0.5 else np.zeros((m, m))
    ss = SS(A, B, C, D)
    lam = np.linalg.eigvals(A)
    assert np.min(np.abs(lam)) / np.max(np.abs(lam)) < 1e-10  # the hard part: ten decades
    assert np.linalg.eigvalsh(Y)[0] > 0
    Lyap = A @ Y + Y @ A.T
    assert np.linalg.eigvalsh(0.5 * (Lyap + Lyap.T))[-1] <= 1e-9 * np.linalg.norm(A) * np.linalg.norm(Y)
    assert np.linalg.norm(B + A @ Y @ C.T) <= 1e-12 * np.linalg.norm(A) * np.linalg.norm(Y) * np.linalg.norm(C)
    r = certify(P(ss))
    assert r.verdict in NI_OK, r.summary
    assert r.check("imaginary-axis poles: j * residue >= 0").passed


def test_rotated_lossless_plant_stays_ni():
    """Rounding an orthogonal change of coordinates leaves round-off-level values of j(G - G*)
    of either sign; a lossless collocated plant (NI by physics) must not be called not_ni."""
    rng = np.random.default_rng(3)
    for n_m, p in ((3, 2), (5, 3)):
        ss = modal_plant(10 ** rng.uniform(0, 3, n_m), np.zeros(n_m), rng.normal(size=(p, n_m)))
        Q, _ = np.linalg.qr(rng.normal(size=(2 * n_m, 2 * n_m)))
        r = certify(P(SS(Q.T @ ss.A @ Q, Q.T @ ss.B, ss.C @ Q)))
        assert r.verdict == "ni", r.summary


def test_spillover_band_extends_to_infinity():
    """Regression: the library's spillover plant (wrong-sign 1500 Hz mode) had its band end at a
    spurious crossing near 7e6 rad/s, and the 1/w^3 Markov check passed with value -6.9 because its
    tolerance eps ||A||^2 (||A|| ~ 9e7 in (q, dq) coordinates) was ~700. Oracle: the 1/w^3
    coefficient of -2 Im G is 2 sum_i c_i zeta_i w_i < 0 here, and lambda_min at 50 digits stays
    negative up to 1e7 rad/s."""

    from higs_cli.io.files import load_plant

    plant = load_plant(PLANTS / "spillover_hf.yaml")
    ss = plant.ss
    r = certify(plant)
    assert r.verdict == "not_ni"
    (b,) = r.violation_bands
    assert b.hi_rad_s is None and 5000 < b.lo_rad_s < 9424.78
    assert not r.check("w -> inf: -(CA^2B + (CA^2B)^T) >= 0 on null(CB + B^T C^T)").passed
    for w in (1e5, 1e6, 1e7):
        assert lam_min_dense(ss, w, dps=50) < 0
    zw = -np.diag(ss.A, 0)[1::2] / 2  # zeta_i w_i from the (q, dq) blocks
    c = ss.C[0, 0::2] * ss.B[1::2, 0]
    assert np.sum(c * zw) < 0
