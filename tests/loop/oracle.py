"""Independent oracles for the HIGS loop certificate (tests only, no import of ``higs_cli.loop``).

- :func:`siso_popov_check`: does some q >= 0 give Re G(jw) + q w Im G(jw) < 1/k for every w in
  [0, inf], including both ends?  A one-variable LP solved by brute force: every frequency gives a
  lower or an upper bound on q; a dense grid plus refinement of the binding frequencies in mpmath.
- :func:`he_z_min_eig`: lambda_min(He Z(jw)), Z(s) = T - T K G(s) + s N G(s), MIMO, any w (w = inf
  means Z(inf) = T + N C B), for dense sweeps of a returned (tau, nu).
- :func:`higs_step`: the integrate-then-project update written out case by case (exact with
  ``fractions.Fraction``), with optional output saturation.
- :func:`discrete_step_matrices`: the quadratic forms of the sampled-loop S-procedure
  (see docs/loop_certificate_proof.md), built from selector matrices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _freq_resp(A, B, C, w):
    """G(jw) for an array of w (SISO or MIMO), by dense solves (fine for the small test plants)."""
    n = A.shape[0]
    M = 1j * np.asarray(w, float)[:, None, None] * np.eye(n) - A[None, :, :]
    X = np.linalg.solve(M, np.broadcast_to(B, (len(w),) + B.shape))
    return C[None, :, :] @ X


def _freq_resp_mp(A, B, C, w, dps=40):
    """G(jw) at one frequency in mpmath (``dps`` digits), SISO: returns an mpc."""
    import mpmath as mp

    with mp.workdps(dps):
        n = A.shape[0]
        M = mp.matrix(n, n)
        for i in range(n):
            for j in range(n):
                M[i, j] = (1j * mp.mpf(w) if i == j else 0) - mp.mpf(A[i, j])
        x = mp.lu_solve(M, mp.matrix([mp.mpf(v) for v in B[:, 0]]))
        return sum(mp.mpf(C[0, j]) * x[j] for j in range(n))


def frequency_grid(A, n_log=20000, per_pole=801):
    """Log grid over 8 decades around the plant's eigenvalue moduli, refined at every resonance."""
    lam = np.linalg.eigvals(A)
    mags = np.abs(lam[np.abs(lam) > 0])
    lo, hi = (mags.min(), mags.max()) if mags.size else (1.0, 1.0)
    ws = [np.logspace(np.log10(lo) - 4, np.log10(hi) + 4, n_log)]
    off = np.sinh(np.linspace(-12, 12, per_pole))  # dense near the peak, reaching far out
    for l in lam:
        if abs(l.imag) > 0:
            wp, s = abs(l.imag), max(abs(l.real), 1e-12 * abs(l))
            ws.append(wp + s * off)
            ws.append([abs(l)])
    w = np.concatenate(ws)
    return np.unique(w[w > 0])


@dataclass(frozen=True)
class PopovCheck:
    """Outcome of :func:`siso_popov_check`.

    ``q_low``/``q_high``: the feasible q form the open interval (q_low, q_high) (q_high may be inf);
    ``q``: a certifying value (None when none exists); ``margin``: min over w of
    1/k - Re G - q w Im G for that q (including both ends); ``reason``: why not, when not.
    """

    certified: bool
    q_low: float
    q_high: float
    q: float | None
    margin: float
    w_low: float | None
    w_high: float | None
    reason: str


def _refine(fun, w, i, sign):
    """Refine an extremum of ``fun`` (sign=+1: max, -1: min) near grid index i, in log w."""
    from scipy.optimize import minimize_scalar

    lo = np.log(w[max(i - 1, 0)])
    hi = np.log(w[min(i + 1, len(w) - 1)])
    if hi <= lo:
        return w[i], fun(w[i])
    def obj(s):
        v = fun(np.exp(s))
        return -sign * v if np.isfinite(v) else 1e300  # not a bound there: never the extremum

    r = minimize_scalar(obj, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
    best_w = np.exp(r.x)
    fw, fi = fun(best_w), fun(w[i])
    return (best_w, fw) if sign * fw >= sign * fi else (w[i], fi)


def siso_popov_check(A, B, C, k, w=None) -> PopovCheck:
    """Decide whether some q >= 0 gives Re G(jw) + q w Im G(jw) < 1/k for all w in [0, inf].

    Each w with b = w Im G < 0 gives q > (Re G - 1/k)/(-b), each w with b > 0 gives
    q < (1/k - Re G)/b, b = 0 needs Re G < 1/k.  w = 0: k G(0) < 1.  w -> inf: Re G -> 0 and
    b -> -CB (D = 0), so 1 + q k CB > 0.  Both tails are otherwise not binding (their bounds tend to
    -inf / +inf).  The binding frequencies are refined with G evaluated in mpmath.
    """
    import mpmath as mp

    A, B, C = (np.asarray(M, float) for M in (A, B, C))
    c = 1.0 / k
    if np.max(np.linalg.eigvals(A).real) >= 0:
        return PopovCheck(False, 0.0, 0.0, None, -np.inf, None, None, "A is not Hurwitz")
    G0 = float(-(C @ np.linalg.solve(A, B))[0, 0])
    if not G0 < c:
        return PopovCheck(False, 0.0, 0.0, None, c - G0, 0.0, 0.0, f"k G(0) = {k * G0:.6g} >= 1 (w = 0)")
    CB = float((C @ B)[0, 0])
    w = frequency_grid(A) if w is None else np.asarray(w, float)
    G = _freq_resp(A, B, C, w)[:, 0, 0]
    a, b = G.real, w * G.imag

    def gmp(x):
        return _freq_resp_mp(A, B, C, x)

    def lower(x):  # bound from a frequency with b < 0 (-inf where not a lower bound)
        g = gmp(x)
        bb = x * g.imag
        return float((g.real - c) / (-bb)) if bb < 0 else -np.inf

    def upper(x):
        g = gmp(x)
        bb = x * g.imag
        return float((c - g.real) / bb) if bb > 0 else np.inf

    with np.errstate(divide="ignore", invalid="ignore"):
        L = np.where(b < 0, (a - c) / (-b), -np.inf)
        U = np.where(b > 0, (c - a) / b, np.inf)
    zero = (b == 0) & (a >= c)
    if np.any(zero):
        wz = float(w[np.argmax(zero)])
        return PopovCheck(False, 0.0, 0.0, None, c - float(a[zero].max()), wz, wz,
                          f"w Im G = 0 and Re G >= 1/k at w = {wz:.6g}")
    q_low, w_low = 0.0, None
    if np.isfinite(L.max()):
        i = int(np.argmax(L))
        w_low, q_low = _refine(lower, w, i, +1)
        q_low = max(q_low, float(L[i]), 0.0)
    q_high, w_high = np.inf, None
    if np.isfinite(U.min()):
        i = int(np.argmin(U))
        w_high, q_high = _refine(upper, w, i, -1)
        q_high = min(q_high, float(U[i]))
    if CB < 0 and c / (-CB) < q_high:
        q_high, w_high = c / (-CB), np.inf
    if not q_low < q_high:
        return PopovCheck(False, q_low, q_high, None, -np.inf, w_low, w_high,
                          f"no q >= 0: needs q > {q_low:.6g} (w = {w_low}) and q < {q_high:.6g} (w = {w_high})")
    q = 0.5 * (q_low + q_high) if np.isfinite(q_high) else 2.0 * q_low + 1.0
    f = c - a - q * b
    i = int(np.argmin(f))
    with mp.workdps(40):
        def fmp(x):
            g = gmp(x)
            return float(c - g.real - q * x * g.imag)
        _, fmin = _refine(fmp, w, i, -1)
    margin = min(fmin, float(f.min()), c - G0, c + q * CB if CB < 0 else c)
    ok = margin > 1e-12 * c
    return PopovCheck(ok, q_low, q_high, q if ok else None, margin, w_low, w_high,
                      "" if ok else f"margin {margin:.3g} <= 0 for q = {q:.6g}")


def he_z_min_eig(A, B, C, K, tau, nu, w):
    """lambda_min(He Z(jw)) for each w (``np.inf`` allowed), Z = T - T K G + s N G, MIMO."""
    A, B, C = (np.asarray(M, float) for M in (A, B, C))
    T, N, Kd = np.diag(tau), np.diag(nu), np.diag(K)
    w = np.atleast_1d(np.asarray(w, float))
    out = np.empty(w.size)
    fin = np.isfinite(w)
    if np.any(fin):
        G = _freq_resp(A, B, C, w[fin])
        s = 1j * w[fin][:, None, None]
        Z = T - T @ Kd @ G + s * (N @ G)
        H = Z + np.conj(np.swapaxes(Z, 1, 2))
        out[fin] = np.linalg.eigvalsh(H)[:, 0]
    if np.any(~fin):
        Zi = T + N @ C @ B
        out[~fin] = np.linalg.eigvalsh(Zi + Zi.T)[0]
    return out


def higs_step(u, e_k, e_k1, k, a, limit=None):
    """One integrate-then-project update, case by case.

    ``u``: HIGS state at sample k (between 0 and k e_k), ``a = T omega_h >= 0``.  Returns
    (state at k+1, applied output at k+1 = sat(state)).  Exact for Fraction inputs.
    """
    cand = u + a * e_k
    bnd = k * e_k1
    lo, hi = (0 * bnd, bnd) if bnd >= 0 else (bnd, 0 * bnd)
    x = hi if cand > hi else max(cand, lo)
    if limit is None:
        return x, x
    return x, (limit if x > limit else max(x, -limit))


def discrete_step_matrices(Ad, Bd, C, k, d=0):
    """Quadratic forms of one step of the sampled HIGS loop with delay ``d``.

    Step variable xi = (x_k, v_k, v_{k-1}, ..., v_{k-d}, v_{k+1}) (v = applied HIGS outputs),
    state z_k = (x_k, v_k, ..., v_{k-d}).  Returns dict with Psi (z_k = Psi xi), Phi
    (z_{k+1} = Phi xi), per-channel lists M1 (sector at k), M2 (sector at k+1), M3 (discrete
    dissipation) in xi-coordinates and R1 (sector at k) in z-coordinates.
    """
    Ad, Bd, C = (np.asarray(M, float) for M in (Ad, Bd, C))
    n, m = Bd.shape
    k = np.asarray(k, float).reshape(m)
    nz = n + m * (d + 1)
    nxi = nz + m
    I = np.eye(nxi)
    Ex = I[:n]
    Ev = [I[n + j * m: n + (j + 1) * m] for j in range(d + 1)]  # v_{k-j}
    Ep = I[nz:]
    Fx1 = Ad @ Ex + Bd @ Ev[d]  # x_{k+1}
    Phi = np.vstack([Fx1, Ep] + Ev[:d])
    Psi = I[:nz]
    Fe0, Fe1 = C @ Ex, C @ Fx1

    def sym(r1, r2):
        M = np.outer(r1, r2)
        return 0.5 * (M + M.T)

    M1 = [sym(Ev[0][i], k[i] * Fe0[i] - Ev[0][i]) for i in range(m)]
    M2 = [sym(Ep[i], k[i] * Fe1[i] - Ep[i]) for i in range(m)]
    M3 = [sym(Ep[i] - Ev[0][i], Fe1[i] - (Ep[i] + Ev[0][i]) / (2 * k[i])) for i in range(m)]
    R1 = [Mi[:nz, :nz] for Mi in M1]  # M1 does not involve v_{k+1}
    return {"Psi": Psi, "Phi": Phi, "M1": M1, "M2": M2, "M3": M3, "R1": R1}


# --- 40-digit definiteness of a published certificate (independent of higs_cli.loop.recheck) -----

def _mpm(a):
    import mpmath as mp

    a = np.atleast_2d(np.asarray(a, float))
    return mp.matrix([[mp.mpf(float(v)) for v in row] for row in a])


def _pos_def(M) -> bool:
    """Cholesky in the working precision succeeds: M is positive definite (up to ~1e-40 relative)."""
    import mpmath as mp

    try:
        mp.cholesky(M)
    except (ValueError, ZeroDivisionError):
        return False
    return True


def continuous_lmis_definite(A, B, C, k, tau, nu, tau_p, P, dps=40):
    """(decrease LMI < 0, positivity LMI > 0) for the continuous certificate, written from the
    formulas of docs/loop_certificate_proof.md section 1.3, in ``dps`` digits (mpmath Cholesky)."""
    import mpmath as mp

    with mp.workdps(dps):
        A, B, C, P = _mpm(A), _mpm(B), _mpm(C), _mpm(P)
        n, m = A.rows, B.cols
        T, N, K, Tp = (mp.diag([mp.mpf(float(v)) for v in x]) for x in (tau, nu, k, tau_p))
        Ki = mp.diag([1 / mp.mpf(float(v)) for v in k])
        top_right = P * B - A.T * C.T * N / 2 + C.T * K * T / 2
        bottom = -(N * C * B + B.T * C.T * N) / 2 - T
        Md = mp.zeros(n + m, n + m)
        Mp = mp.zeros(n + m, n + m)
        X = -C.T * N / 2 - C.T * K * Tp / 2
        PA = P * A + A.T * P
        Y = N * Ki / 2 + Tp
        for i in range(n):
            for j in range(n):
                Md[i, j], Mp[i, j] = PA[i, j], P[i, j]
            for j in range(m):
                Md[i, n + j] = Md[n + j, i] = top_right[i, j]
                Mp[i, n + j] = Mp[n + j, i] = X[i, j]
        for i in range(m):
            for j in range(m):
                Md[n + i, n + j] = (bottom[i, j] + bottom[j, i]) / 2
                Mp[n + i, n + j] = Y[i, j]
        return _pos_def(-Md), _pos_def(Mp)


def _expm_taylor(M, terms=60, squarings=12):
    """exp(M) by scaling, a Taylor series and squaring (mpmath matrices)."""
    import mpmath as mp

    S = M / mp.mpf(2) ** squarings
    E = mp.eye(M.rows)
    term = mp.eye(M.rows)
    for j in range(1, terms):
        term = term * S / j
        E = E + term
    for _ in range(squarings):
        E = E * E
    return E


def discrete_lmis_definite(A, B, C, k, sample_rate_hz, d, a, b, mu, a_pos, P, dps=40):
    """(decrease LMI < 0, positivity LMI > 0) for the sampled certificate in z = (x_k, v_k, ..., v_k-d),
    from the formulas of docs/loop_certificate_proof.md section 2.2 with the exact ZOH in ``dps`` digits."""
    import mpmath as mp

    with mp.workdps(dps):
        A, B, C = np.asarray(A, float), np.asarray(B, float), np.asarray(C, float)
        n, m = B.shape
        aug = np.zeros((n + m, n + m))
        aug[:n, :n], aug[:n, n:] = A, B
        E = _expm_taylor(_mpm(aug) / mp.mpf(float(sample_rate_hz)))
        nz = n + m * (d + 1)
        nxi = nz + m

        def row(idx):  # the xi-row selecting one coordinate
            r = [mp.mpf(0)] * nxi
            r[idx] = mp.mpf(1)
            return r

        x1 = [[sum((E[i, j] * (1 if jj == j else 0) for j in range(n)), mp.mpf(0)) for jj in range(nxi)] for i in range(n)]
        for i in range(n):  # x_{k+1} = Ad x_k + Bd v_{k-d}
            for c in range(m):
                x1[i][n + d * m + c] += E[i, n + c]
        Phi = x1 + [row(nz + c) for c in range(m)] + [row(n + j * m + c) for j in range(d) for c in range(m)]
        Psi = [row(i) for i in range(nz)]
        Phi, Psi = mp.matrix(Phi), mp.matrix(Psi)

        def lin(coeffs):  # a row from {index: coefficient}
            r = [mp.mpf(0)] * nxi
            for i, v in coeffs.items():
                r[i] += v
            return mp.matrix([r])

        def sym(r1, r2):
            M = r1.T * r2
            return (M + M.T) / 2

        Pm = _mpm(P)
        Md = Phi.T * Pm * Phi - Psi.T * Pm * Psi
        Mp = Pm.copy()
        Cm = _mpm(C)
        for c in range(m):
            kk = mp.mpf(float(k[c]))
            e0 = lin({j: Cm[c, j] for j in range(n)})
            e1 = Cm[c, :] * mp.matrix(x1)
            e1 = mp.matrix([[e1[0, j] for j in range(nxi)]])
            v0, v1 = lin({n + c: mp.mpf(1)}), lin({nz + c: mp.mpf(1)})
            S0 = sym(v0, kk * e0 - v0)
            S1 = sym(v1, kk * e1 - v1)
            D = sym(v1 - v0, e1 - (v1 + v0) / (2 * kk))
            Md += mp.mpf(float(a[c])) * S0 + mp.mpf(float(b[c])) * S1 + mp.mpf(float(mu[c])) * D
            for i in range(nz):
                for j in range(nz):
                    Mp[i, j] -= mp.mpf(float(a_pos[c])) * S0[i, j]
        return _pos_def(-Md), _pos_def(Mp)


def certificate_definite(cert, ss):
    """(decrease < 0, positivity > 0) of a published LoopCertificate (plant coordinates, 40 digits)."""
    ma = cert.multipliers_all
    if cert.engine == "continuous":
        return continuous_lmis_definite(ss.A, ss.B, ss.C, cert.k_h, ma["tau"], ma["nu_s"], ma["tau_positivity"], cert.P)
    return discrete_lmis_definite(ss.A, ss.B, ss.C, cert.k_h, cert.sample_rate_hz, cert.delay_samples,
                                  ma["tau_sector_k"], ma["tau_sector_k1"], ma["nu_dissipation"], ma["tau_positivity"],
                                  cert.P)
