"""Exact checks of the derivation behind the HIGS loop certificate (docs/loop_certificate_proof.md).

Independent of ``higs_cli.loop``: sympy identities for the continuous loop (W' in both HIGS modes, the
KYP frequency form, the w = inf term, the SISO reduction, why positivity follows from the decrease
LMI) and for the sampled loop (the discrete dissipation of integrate-then-project in every clip case,
exact rational brute force, float brute force, the quadratic forms of the sampled S-procedure checked
along simulated runs with delay and saturation).
"""

from __future__ import annotations

import random
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

sp = pytest.importorskip("sympy")

from tests.loop.oracle import discrete_step_matrices, higs_step

N_ST, M_IN = 2, 2  # generic symbolic sizes: enough to see every cross term of a MIMO loop


def _sym_matrix(name, r, c, **kw):
    return sp.Matrix(r, c, lambda i, j: sp.Symbol(f"{name}{i}{j}", **kw))


def _sym_diag(name, m, **kw):
    return sp.diag(*[sp.Symbol(f"{name}{i}", **kw) for i in range(m)])


def _sym_spd(name, n):
    return sp.Matrix(n, n, lambda i, j: sp.Symbol(f"{name}{min(i, j)}{max(i, j)}", real=True))


@pytest.fixture(scope="module")
def loop_symbols():
    A = _sym_matrix("a", N_ST, N_ST, real=True)
    B = _sym_matrix("b", N_ST, M_IN, real=True)
    C = _sym_matrix("c", M_IN, N_ST, real=True)
    P = _sym_spd("p", N_ST)
    K = _sym_diag("k", M_IN, positive=True)
    N = _sym_diag("nu", M_IN, nonnegative=True)
    T = _sym_diag("tau", M_IN, nonnegative=True)
    x = _sym_matrix("x", N_ST, 1, real=True)
    u = _sym_matrix("u", M_IN, 1, real=True)
    return A, B, C, P, K, N, T, x, u


def _W(P, N, K, C, x, u):
    return (x.T * P * x - u.T * N * C * x + sp.Rational(1, 2) * u.T * N * K.inv() * u)[0, 0]


def _q(P, N, A, B, C, x, u):
    xd = A * x + B * u
    return (2 * x.T * P * xd - u.T * N * C * xd)[0, 0]


def _zero(expr):
    return sp.expand(expr) == 0


# ---------------------------------------------------------------- continuous loop

def test_w_dot_splits_into_q_minus_dissipation(loop_symbols):
    """dW/dt = q(x,u) - u'^T N (C x - K^-1 u) for any u' (chain rule, no mode assumed)."""
    A, B, C, P, K, N, _T, x, u = loop_symbols
    ud = _sym_matrix("ud", M_IN, 1, real=True)
    W = _W(P, N, K, C, x, u)
    xd = A * x + B * u
    Wd = sum(sp.diff(W, x[i]) * xd[i] for i in range(N_ST)) + sum(sp.diff(W, u[i]) * ud[i] for i in range(M_IN))
    rhs = _q(P, N, A, B, C, x, u) - (ud.T * N * (C * x - K.inv() * u))[0, 0]
    assert _zero(Wd - rhs)


def test_dissipation_term_in_both_modes():
    """Per channel: integrator mode gives (omega/k) e (k e - u) >= 0 on the sector, gain mode 0."""
    e, k, om, nu = sp.symbols("e k omega nu", real=True)
    lam = sp.Symbol("lam", real=True)
    u = sp.Symbol("u", real=True)
    term = lambda u_, ud_: nu * ud_ * (e - u_ / k)
    # integrator mode
    assert _zero(term(u, om * e) - nu * om / k * e * (k * e - u))
    # on the sector u = lam k e with lam in [0, 1] (the sector u (k e - u) >= 0 is exactly that):
    assert _zero((u * (k * e - u)).subs(u, lam * k * e) - lam * (1 - lam) * k**2 * e**2)
    assert _zero((e * (k * e - u)).subs(u, lam * k * e) - (1 - lam) * k * e**2)
    # gain mode: u = k e, u' = k e' (any e'): the factor e - u/k vanishes
    ed = sp.Symbol("ed", real=True)
    assert _zero(term(k * e, k * ed))


def _decrease_form(A, B, C, P, K, N, T):
    """Block matrix of q + sum tau_i u_i (k_i C_i x - u_i) in xi = (x, u)."""
    Q11 = P * A + A.T * P
    Q12 = P * B - A.T * C.T * N / 2 + C.T * K * T / 2
    Q22 = -(N * C * B + B.T * C.T * N) / 2 - T
    return Q11, Q12, Q22


def test_decrease_block_matrix_is_q_plus_sector(loop_symbols):
    A, B, C, P, K, N, T, x, u = loop_symbols
    Q11, Q12, Q22 = _decrease_form(A, B, C, P, K, N, T)
    form = (x.T * Q11 * x + 2 * x.T * Q12 * u + u.T * Q22 * u)[0, 0]
    sector = (u.T * T * (K * C * x - u))[0, 0]
    assert _zero(form - _q(P, N, A, B, C, x, u) - sector)


def test_kyp_frequency_form_is_minus_half_he_z(loop_symbols):
    """With x = (jw - A)^-1 B u: xi^H (decrease form) xi = -1/2 u^H He(Z(jw)) u, the CB terms and P cancel.

    X stands for (jw I - A)^-1 B: the only fact used is A X = jw X - B.
    """
    A, B, C, P, K, N, T, _x, _u = loop_symbols
    w = sp.Symbol("w", real=True)
    s = sp.I * w
    X = _sym_matrix("xr", N_ST, M_IN, real=True) + sp.I * _sym_matrix("xi", N_ST, M_IN, real=True)
    Y = s * X - B  # = A X
    _Q11, _Q12, Q22 = _decrease_form(A, B, C, P, K, N, T)
    # X^H Q11 X = X^H P (A X) + (A X)^H P X ; X^H Q12 with X^H A^T = Y^H
    Q12_x = X.H * P * B - Y.H * C.T * N / 2 + X.H * C.T * K * T / 2
    F = X.H * P * Y + Y.H * P * X + Q12_x + Q12_x.H + Q22
    G = C * X
    Z = T - T * K * G + s * N * G
    diff = F + (Z + Z.H) / 2
    assert all(_zero(d) for d in diff)


def test_kyp_point_at_infinity(loop_symbols):
    """w = inf: the KYP vector is (0, u), so the condition is Q22 < 0  <=>  He(T + N C B) > 0, and
    Z(inf) = T + N C B because s G(s) -> C B (D = 0); the next term of s G(s) is C A B / s."""
    A, B, C, P, K, N, T, _x, _u = loop_symbols
    _Q11, _Q12, Q22 = _decrease_form(A, B, C, P, K, N, T)
    Zinf = T + N * C * B
    assert all(_zero(d) for d in (Q22 + (Zinf + Zinf.T) / 2))
    s = sp.Symbol("s")
    a = _sym_matrix("a", 2, 2, real=True)
    b = _sym_matrix("b", 2, 1, real=True)
    c = _sym_matrix("c", 1, 2, real=True)
    t = sp.Symbol("t")
    Gs = (c * (s * sp.eye(2) - a).adjugate() * b)[0, 0] / (s * sp.eye(2) - a).det()

    def at_infinity(expr):  # rational in s: s = 1/t, cancel, t = 0
        return sp.cancel(expr.subs(s, 1 / t)).subs(t, 0)

    assert _zero(at_infinity(s * Gs) - (c * b)[0, 0])
    assert _zero(at_infinity(s * (s * Gs - (c * b)[0, 0])) - (c * a * b)[0, 0])


def test_siso_reduction_and_circle_criterion():
    """SISO: He Z = 2 tau k (1/k - Re G - q w Im G), q = nu/(tau k); nu = 0: the circle criterion
    Re G < 1/k; w = inf: He Z(inf) = 2 tau (1 + q k CB)."""
    tau, k = sp.symbols("tau k", positive=True)
    nu = sp.Symbol("nu", nonnegative=True)
    w, gr, gi, cb = sp.symbols("w gr gi cb", real=True)
    G = gr + sp.I * gi
    Z = tau - tau * k * G + sp.I * w * nu * G
    heZ = sp.expand(Z + sp.conjugate(Z))
    q = nu / (tau * k)
    assert _zero(heZ - 2 * tau * k * (1 / k - gr - q * w * gi))
    assert _zero(heZ.subs(nu, 0) - 2 * tau * (1 - k * gr))
    assert _zero(2 * (tau + nu * cb) - 2 * tau * (1 + q * k * cb))
    # w = 0 forces tau > 0: He Z(0) = 2 tau (1 - k G(0)) (G(0) real), so dividing by tau is legitimate
    assert _zero(heZ.subs({w: 0, gi: 0}) - 2 * tau * (1 - k * gr))


def test_positivity_follows_from_decrease(loop_symbols):
    """The identities behind 'decrease LMI + A Hurwitz => W > 0 on the sector set':
    (i) W(x,u) - W(x,KCx) = sum nu_i/(2 k_i) (u_i - k_i e_i)^2 (u = KCx minimises W over u);
    (ii) the sector term vanishes at u = KCx and q(x,KCx) = 2 x^T Pt (A + BKC) x, Pt = P - C^T K N C / 2;
    (iii) gain c K with multipliers (T, c N) has Z_c = c Z + (1 - c) T (homotopy to the stable A);
    (iv) at a gain-loop pole, K G v = v, v^H He Z v = 0 (SISO: G = 1/k)."""
    A, B, C, P, K, N, T, x, u = loop_symbols
    e = C * x
    W = _W(P, N, K, C, x, u)
    Wg = _W(P, N, K, C, x, K * e)
    sq = sum(N[i, i] / (2 * K[i, i]) * (u[i] - K[i, i] * e[i]) ** 2 for i in range(M_IN))
    assert _zero(W - Wg - sq)
    Pt = P - C.T * K * N * C / 2
    assert _zero(((K * e).T * T * (K * C * x - K * e))[0, 0])
    assert _zero(_q(P, N, A, B, C, x, K * e) - (2 * x.T * Pt * (A + B * K * C) * x)[0, 0])
    assert _zero(Wg - (x.T * Pt * x)[0, 0])
    cc, s = sp.symbols("c s")
    G = _sym_matrix("g", M_IN, M_IN)
    Z = T - T * K * G + s * N * G
    Zc = T - T * (cc * K) * G + s * (cc * N) * G
    assert all(_zero(d) for d in (Zc - (cc * Z + (1 - cc) * T)))
    tau, k = sp.symbols("tau k", positive=True)
    nu, w = sp.symbols("nu w", real=True)
    z1 = tau - tau * k / k + sp.I * w * nu / k
    assert _zero(z1 + sp.conjugate(z1))


def test_decrease_lmi_solutions_have_positive_w():
    """Numerical side of the same claim: for random stable non-NI plants where the decrease LMI is
    feasible, every solution found gives Pt = P - C^T K N C/2 > 0 (checked in float64 from P)."""
    cp = pytest.importorskip("cvxpy")
    rng = np.random.default_rng(7)
    found = 0
    for trial in range(40):
        if found >= 6:
            break
        n = 3
        A = rng.standard_normal((n, n))
        A -= (np.max(np.linalg.eigvals(A).real) + 0.3) * np.eye(n)
        B, C = rng.standard_normal((n, 1)), rng.standard_normal((1, n))
        G0 = float(-(C @ np.linalg.solve(A, B))[0, 0])
        k = 0.5 / G0 if G0 > 0 else 1.0
        P = cp.Variable((n, n), symmetric=True)
        nu, tau = cp.Variable(nonneg=True), cp.Variable(nonneg=True)
        CB = float((C @ B)[0, 0])
        Q11 = P @ A + A.T @ P
        Q12 = P @ B - nu * (A.T @ C.T) / 2 + tau * k * C.T / 2
        Q22 = cp.reshape(-nu * CB - tau, (1, 1), order="F")
        M = cp.bmat([[Q11, Q12], [Q12.T, Q22]])
        eps = 1e-3
        prob = cp.Problem(cp.Minimize(0), [(M + M.T) / 2 << -eps * np.eye(n + 1), tau + nu <= 1])
        prob.solve(solver="CLARABEL")
        if P.value is None:
            continue
        Pv, nv, tv = P.value, float(nu.value), float(tau.value)
        Mv = np.block([[Pv @ A + A.T @ Pv, Pv @ B - nv * A.T @ C.T / 2 + tv * k * C.T / 2],
                       [(Pv @ B - nv * A.T @ C.T / 2 + tv * k * C.T / 2).T, np.array([[-nv * CB - tv]])]])
        if np.linalg.eigvalsh(Mv).max() >= -eps / 10:
            continue  # not a verified solution: proves nothing either way
        found += 1
        Pt = Pv - nv * k * C.T @ C / 2
        assert np.linalg.eigvalsh(Pt).min() > 0, (trial, np.linalg.eigvalsh(Pt))
    assert found >= 6


# ---------------------------------------------------------------- sampled loop

def _dissipation(u, u1, e1, k):
    """(u_{k+1} - u_k)(e_{k+1} - (u_{k+1} + u_k)/(2k)): V_{k+1} - V_k <= e_{k+1}(u_{k+1} - u_k)."""
    return (u1 - u) * (e1 - (u1 + u) / (2 * k))


def _nonneg_coeffs(expr, gens):
    poly = sp.Poly(sp.expand(expr), *gens)
    return all(c >= 0 for c in poly.coeffs())


def test_discrete_dissipation_every_clip_case_symbolic():
    """Integrate-then-project, every case, exactly.  All symbols >= 0: mu, sig place u_k in the
    sector at k (|u_k| = mu, |k e_k| = mu + sig), a = T omega_h, beta = |k e_{k+1}|, r a slack,
    kap = 1/k.  In each case the dissipation is a polynomial with nonnegative coefficients or
    kap/2 times a square, and the clip cases that cannot occur are shown impossible."""
    mu, sig, a, beta, r, kap = sp.symbols("mu sig a beta r kap", nonnegative=True)
    gens = (mu, sig, a, beta, r, kap)
    k = 1 / kap
    for s0 in (1, -1):          # sign of e_k
        u = s0 * mu
        ek = s0 * kap * (mu + sig)
        c = u + a * ek          # the integrated candidate
        assert _nonneg_coeffs(s0 * c, gens)  # c has the sign of e_k: u_k and a e_k agree in sign
        for s1 in (1, -1):      # sign of e_{k+1}
            e1 = s1 * kap * beta
            if s0 != s1:
                # c lies on the far side of 0 from the interval between 0 and k e_{k+1} (or is 0): u1 = 0
                d = _dissipation(u, 0, e1, k)
                assert _nonneg_coeffs(d, gens)
                continue
            # c inside the interval: |c| + r = beta, u1 = c
            d_in = _dissipation(u, c, e1, k).subs(beta, s0 * c + r)
            assert _nonneg_coeffs(d_in, gens)
            # c beyond k e_{k+1}: u1 = k e_{k+1} = s1 beta
            d_out = _dissipation(u, s1 * beta, e1, k)
            assert sp.expand(d_out - kap / 2 * (beta - mu) ** 2) == 0
            # (c on the wrong side of 0 is impossible here: s0 c >= 0 was shown above)


def _rat_cases():
    vals = [Fraction(v) for v in (-2, -1, Fraction(-1, 2), 0, Fraction(1, 3), 1, 2)]
    for k in (Fraction(1, 2), Fraction(1), Fraction(7, 3)):
        for a in (Fraction(0), Fraction(1, 5), Fraction(1), Fraction(9)):
            for ek in vals:
                for e1 in vals:
                    for lam in (Fraction(0), Fraction(1, 3), Fraction(1)):  # u_k = lam k e_k, both ends included
                        for lim in (None, Fraction(1, 4), Fraction(1), Fraction(5)):
                            yield k, a, ek, e1, lam * k * ek, lim


def _check_step(k, a, ek, e1, u, lim):
    u1, v1 = higs_step(u, ek, e1, k, a, lim)
    b = k * e1
    assert u1 == min(max(u + a * ek, min(0 * b, b)), max(0 * b, b))  # the README's clip formula
    vk = u if lim is None else min(max(u, -lim), lim)
    for cur, nxt in ((u, u1), (vk, v1)):     # HIGS state and applied (saturated) output
        assert cur * (k * ek - cur) >= 0       # sector at k
        assert nxt * (k * e1 - nxt) >= 0       # sector at k+1
        assert _dissipation(cur, nxt, e1, k) >= 0


def test_discrete_dissipation_exact_rational_grid():
    """Every sign pattern, zero inputs, both sector ends, a = 0, with and without saturation:
    exact rational arithmetic, no tolerance."""
    n = 0
    for case in _rat_cases():
        _check_step(*case)
        n += 1
    assert n == 3 * 4 * 7 * 7 * 3 * 4


def test_discrete_dissipation_exact_random_rationals():
    rng = random.Random(11)

    def rat():
        return Fraction(rng.randint(-10**6, 10**6), rng.randint(1, 10**4))

    for _ in range(4000):
        k = abs(rat()) + Fraction(1, 10**4)
        a = abs(rat()) if rng.random() < 0.9 else Fraction(0)
        ek, e1 = rat(), rat()
        if rng.random() < 0.1:
            e1 = -ek  # sign flip of the same size
        lam = Fraction(rng.randint(0, 1000), 1000)
        lim = None if rng.random() < 0.5 else abs(rat()) + Fraction(1, 10**6)
        _check_step(k, a, ek, e1, lam * k * ek, lim)


@settings(max_examples=400, deadline=None)
@given(k=st.floats(1e-3, 1e3), a=st.floats(0, 1e3), ek=st.floats(-1e3, 1e3), e1=st.floats(-1e3, 1e3),
       lam=st.floats(0, 1), lim=st.one_of(st.none(), st.floats(1e-3, 1e3)))
def test_discrete_dissipation_float(k, a, ek, e1, lam, lim):
    """float64, the arithmetic the kernels use: the sector holds exactly (the projection compares with
    the very product k e), the dissipation up to round-off of its own terms."""
    u = min(max(lam * k * ek, min(0.0, k * ek)), max(0.0, k * ek))
    u1, v1 = higs_step(u, ek, e1, k, a, lim)
    vk = u if lim is None else min(max(u, -lim), lim)
    b = k * e1
    for cur, nxt in ((u, u1), (vk, v1)):
        assert min(0.0, b) <= nxt <= max(0.0, b)
        d = nxt - cur
        tol = 8 * np.finfo(float).eps * abs(d) * (abs(e1) + (abs(nxt) + abs(cur)) / k)
        assert _dissipation(cur, nxt, e1, k) >= -tol


@pytest.mark.parametrize("d", [0, 1, 2])
def test_step_matrices_reproduce_the_constraints(d):
    """xi^T M xi equals each constraint computed directly; Phi xi is the next state."""
    rng = np.random.default_rng(3 + d)
    n, m = 3, 2
    Ad, Bd, C = rng.standard_normal((n, n)), rng.standard_normal((n, m)), rng.standard_normal((m, n))
    k = np.array([0.7, 2.5])
    mats = discrete_step_matrices(Ad, Bd, C, k, d)
    for _ in range(20):
        x = rng.standard_normal(n)
        v = rng.standard_normal((d + 1, m))   # v_k, v_{k-1}, ..., v_{k-d}
        vp = rng.standard_normal(m)           # v_{k+1}
        xi = np.concatenate([x, v.ravel(), vp])
        x1 = Ad @ x + Bd @ v[d]
        e0, e1 = C @ x, C @ x1
        z1 = np.concatenate([x1, vp, v[:d].ravel()])
        scale = 1 + xi @ xi * (1 + np.abs(Ad).max() + np.abs(Bd).max()) * (1 + np.abs(C).max()) * k.max()
        assert np.allclose(mats["Phi"] @ xi, z1, rtol=0, atol=1e-13 * scale)
        assert np.allclose(mats["Psi"] @ xi, xi[: n + m * (d + 1)])
        for i in range(m):
            want = (v[0, i] * (k[i] * e0[i] - v[0, i]),
                    vp[i] * (k[i] * e1[i] - vp[i]),
                    (vp[i] - v[0, i]) * (e1[i] - (vp[i] + v[0, i]) / (2 * k[i])))
            got = [xi @ mats[key][i] @ xi for key in ("M1", "M2", "M3")]
            assert np.allclose(got, want, rtol=0, atol=1e-12 * scale)
            z = xi[: n + m * (d + 1)]
            assert np.isclose(z @ mats["R1"][i] @ z, want[0], rtol=0, atol=1e-12 * scale)


@pytest.mark.parametrize("d,limited", [(0, False), (1, True), (2, False), (2, True)])
def test_sampled_runs_satisfy_the_constraint_set(d, limited):
    """Along runs of the project's own sampled-loop kernel (delay d, saturation), every step's
    xi = (x_k, v_k..v_{k-d}, v_{k+1}) satisfies the sector at k and k+1 and the discrete
    dissipation, and the applied input is v_{k-d}: the constraint set describes the loop the
    device runs."""
    from scipy.linalg import expm

    from higs_cli.sim import kernels

    rng = np.random.default_rng(20 + d)
    n, m, Ts = 4, 2, 1e-2
    Ac = rng.standard_normal((n, n))
    Ac -= (np.max(np.linalg.eigvals(Ac).real) + 0.1) * np.eye(n)  # a stable plant, not NI in general
    Bc, C = rng.standard_normal((n, m)), rng.standard_normal((m, n))
    E = expm(np.block([[Ac, Bc], [np.zeros((m, n + m))]]) * Ts)
    Ad, Bd = E[:n, :n], E[:n, n:]
    k_h = np.array([0.8, 1.7])
    Tom = Ts * np.array([0.3, 40.0])
    limit = np.array([0.05, 0.2]) if limited else np.full(m, np.inf)
    N = 3000
    w = np.zeros((N, m))
    w[:50] = rng.standard_normal(m)  # a kick, then free response
    x0 = rng.standard_normal(n)
    X, Y, U, XH, Ee = (np.empty((N, s)) for s in (n, m, m, m, m))
    M = np.empty((N, m), np.int8)
    steps, events, diverged = kernels.loop_generic(Ad, Bd, C, np.zeros((m, m)), w, 1, k_h, Tom, d, limit, x0,
                                                   1e12, X, Y, U, XH, Ee, M)
    assert steps == N and not diverged
    assert events > 20                                   # gain-mode projections do occur
    assert not limited or np.any(np.abs(XH) > limit)     # and the saturation is active
    V = np.clip(XH, -limit, limit)                       # applied HIGS outputs v_j
    Vd = np.vstack([np.zeros((d, m)), V])                # Vd[j + d] = v_j, v_j = 0 for j < 0
    assert np.allclose(U - w, Vd[:N], rtol=0, atol=1e-15 * (1 + np.abs(w).max()))  # u_k = v_{k-d} + w_k
    mats = discrete_step_matrices(Ad, Bd, C, k_h, d)
    for kk in range(50 + d, N - 1):                      # w = 0 from here: the autonomous loop
        hist = [Vd[kk - j + d] for j in range(d + 1)]
        xi = np.concatenate([X[kk], np.concatenate(hist), V[kk + 1]])
        tol = 1e-10 * (xi @ xi) * (1 + k_h.max())
        for key in ("M1", "M2", "M3"):
            for Mi in mats[key]:
                assert xi @ Mi @ xi >= -tol, (key, kk)


def test_positivity_block_matrix(loop_symbols):
    """The positivity LMI's matrix is W - sum tau~_i u_i (k_i e_i - u_i) in xi = (x, u)."""
    _A, _B, C, P, K, N, _T, x, u = loop_symbols
    Tp = _sym_diag("taup", M_IN, nonnegative=True)
    M12 = -C.T * N / 2 - C.T * K * Tp / 2
    M22 = N * K.inv() / 2 + Tp
    form = (x.T * P * x + 2 * x.T * M12 * u + u.T * M22 * u)[0, 0]
    assert _zero(form - _W(P, N, K, C, x, u) + (u.T * Tp * (K * C * x - u))[0, 0])


def test_sampled_certificate_holds_along_kernel_runs():
    """End to end for the sampled theory: solve the two LMIs of the docs (cvxpy, matrices from the
    oracle) for 1/(s^2 + 0.02 s + 1), T = 0.5 s, one sample of delay, k = 0.9; recheck them in
    float64; then W(z_k) never increases along kernel runs with T omega_h over four decades, with
    and without an output limit (the limit is not part of the LMIs)."""
    cp = pytest.importorskip("cvxpy")
    from scipy.linalg import expm

    from higs_cli.sim import kernels

    A = np.array([[0.0, 1.0], [-1.0, -0.02]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0]])
    Ts, d, k = 0.5, 1, 0.9
    E = expm(np.block([[A, B], [np.zeros((1, 3))]]) * Ts)
    Ad, Bd = E[:2, :2], E[:2, 2:]
    mats = discrete_step_matrices(Ad, Bd, C, [k], d)
    Phi, Psi = mats["Phi"], mats["Psi"]
    nz, nxi = Psi.shape
    S = cp.Variable((nz, nz), symmetric=True)
    l0, l1, mu, lp = (cp.Variable(nonneg=True) for _ in range(4))
    dec = Phi.T @ S @ Phi - Psi.T @ S @ Psi + l0 * mats["M1"][0] + l1 * mats["M2"][0] + mu * mats["M3"][0]
    pos = S - lp * mats["R1"][0]
    eps = 1e-4
    cp.Problem(cp.Minimize(0), [(dec + dec.T) / 2 << -eps * np.eye(nxi), (pos + pos.T) / 2 >> eps * np.eye(nz),
                                cp.trace(S) <= 1e3]).solve(solver="CLARABEL")
    Sv = (S.value + S.value.T) / 2
    lv = [float(v.value) for v in (l0, l1, mu, lp)]
    assert min(lv) >= 0
    Dv = Phi.T @ Sv @ Phi - Psi.T @ Sv @ Psi + lv[0] * mats["M1"][0] + lv[1] * mats["M2"][0] + lv[2] * mats["M3"][0]
    assert np.linalg.eigvalsh(Dv).max() < -eps / 2
    assert np.linalg.eigvalsh(Sv - lv[3] * mats["R1"][0]).min() > eps / 2
    rng = np.random.default_rng(4)
    N = 3000
    for trial in range(8):
        Tom = np.array([Ts * 10 ** rng.uniform(-2, 2)])
        limit = np.array([0.3 if trial % 2 else np.inf])
        w = np.zeros((N, 1))
        w[:5] = rng.standard_normal()
        X, Y, U, XH, Ee = (np.empty((N, s)) for s in (2, 1, 1, 1, 1))
        M = np.empty((N, 1), np.int8)
        kernels.loop_generic(Ad, Bd, C, np.zeros((1, 1)), w, 1, np.array([k]), Tom, d, limit,
                             3 * rng.standard_normal(2), 1e12, X, Y, U, XH, Ee, M)
        V = np.clip(XH, -limit, limit)
        Z = np.hstack([X[5 + d:], V[5 + d:], V[5:-d]])   # z_k = (x_k, v_k, v_{k-1})
        Wk = np.einsum("ki,ij,kj->k", Z, Sv, Z)
        # round-off of the quadratic form; the floor covers states decayed to subnormal numbers
        tol = 1e-12 * np.abs(Sv).max() * np.einsum("ki,ki->k", Z, Z)[:-1] + 1e-300
        assert np.all(np.diff(Wk) <= tol)
        assert Wk[-1] < 1e-3 * Wk[0]


# --- section 4: a certificate at c K (c >= 1) gives one at K ---------------------------------------

def test_lower_gain_continuous_identities(loop_symbols):
    """With (c T, N) at K against (T, N) at c K: the decrease forms differ by -(c - 1) u'T u, the
    positivity forms (multiplier c T' against T') by (1 - 1/c) u'N K^-1 u / 2 + (c - 1) u'T'u."""
    A, B, C, P, K, N, T, x, u = loop_symbols
    c = sp.Symbol("c", positive=True)
    Tp = _sym_diag("tp", M_IN, nonnegative=True)
    q = _q(P, N, A, B, C, x, u)

    def dec(Kg, Tg):  # q + sum_i tau_i u_i (k_i e_i - u_i)
        return q + (u.T * Tg * (Kg * C * x - u))[0, 0]

    def pos(Kg, Tg):  # W - sum_i tau'_i u_i (k_i e_i - u_i)
        return _W(P, N, Kg, C, x, u) - (u.T * Tg * (Kg * C * x - u))[0, 0]

    assert sp.expand(dec(K, c * T) - dec(c * K, T) + (c - 1) * (u.T * T * u)[0, 0]) == 0
    want = (1 - 1 / c) * (u.T * N * K.inv() * u)[0, 0] / 2 + (c - 1) * (u.T * Tp * u)[0, 0]
    assert sp.simplify(pos(K, c * Tp) - pos(c * K, Tp) - want) == 0


def test_lower_gain_discrete_identities():
    """Per channel: S0 at c k is c S0 + (c - 1) h_k^2 at k (S1 likewise), mu D at c k is mu D at k plus
    mu (1 - 1/c)/(2k) (h_k+1^2 - h_k^2); so with W' = W + mu (1 - 1/c)/(2k) h_k^2 and multipliers
    (c a, c b, mu) the decrease form at k is the one at c k minus (c - 1)(a h_k^2 + b h_k+1^2)."""
    e0, e1, h0, h1, dW = sp.symbols("e0 e1 h0 h1 dW", real=True)
    k, c, a, b, mu = sp.symbols("k c a b mu", positive=True)

    def S(h, e, kk):
        return h * (kk * e - h)

    def D(kk):
        return (h1 - h0) * (e1 - (h1 + h0) / (2 * kk))

    assert sp.expand(S(h0, e0, c * k) - c * S(h0, e0, k) - (c - 1) * h0 ** 2) == 0
    alpha = (1 - 1 / c) / (2 * k)
    assert sp.simplify(D(c * k) - D(k) - alpha * (h1 ** 2 - h0 ** 2)) == 0
    at_ck = dW + a * S(h0, e0, c * k) + b * S(h1, e1, c * k) + mu * D(c * k)
    at_k = (dW + mu * alpha * (h1 ** 2 - h0 ** 2)) + c * a * S(h0, e0, k) + c * b * S(h1, e1, k) + mu * D(k)
    assert sp.simplify(at_k - (at_ck - (c - 1) * (a * h0 ** 2 + b * h1 ** 2))) == 0
    # positivity with c a': W' - c a' S0(k) = (W - a' S0(c k)) + mu alpha h_k^2 + (c - 1) a' h_k^2
    ap, Wz = sp.symbols("ap Wz", real=True)
    lhs = (Wz + mu * alpha * h0 ** 2) - c * ap * S(h0, e0, k)
    assert sp.simplify(lhs - ((Wz - ap * S(h0, e0, c * k)) + mu * alpha * h0 ** 2 + (c - 1) * ap * h0 ** 2)) == 0
