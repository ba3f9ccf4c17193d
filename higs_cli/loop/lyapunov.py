"""P of the continuous loop certificate from the decrease and positivity LMIs, and their float64 checks.

With multipliers (tau, nu) fixed, in the scaled, time-normalized data of :mod:`higs_cli.loop.problem`:

    decrease   M_dec = [[P A + A^T P, P B + S], [., -R]] < 0,   S = (C^T K T - A^T C^T N)/2,
                                                                 R = T + (N C B + B^T C^T N)/2,
    positivity M_pos = [[P, -C^T (N + K T')/2], [., N K^-1 / 2 + T']] > 0,   T' = diag(tau') >= 0.

(The quadratic forms of W' plus the sector S-procedure term, and of W minus the sector term, in
the variables (x, u).) By the KYP lemma M_dec < 0 has a solution iff Z is SPR. P is found by
maximizing the common margin t; the returned P, tau' are then checked from scratch: both matrices
are rebuilt in float64 and their extreme eigenvalues compared with a round-off bound of their
terms; the same is reported in the plant's original coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from higs_cli.loop.problem import LoopData
from higs_cli.loop.sdp import LMIBlock, maximize_margin

_EPS = np.finfo(float).eps


def sym_basis(n: int) -> np.ndarray:
    """Basis of symmetric n x n matrices, shape (n(n+1)/2, n, n)."""
    iu = np.triu_indices(n)
    out = np.zeros((iu[0].size, n, n))
    for k, (i, j) in enumerate(zip(*iu)):
        out[k, i, j] = out[k, j, i] = 1.0
    return out


def lmi_matrices(A, B, C, k_h, tau, nu, P, tau_p) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(M_dec, M_pos, size of M_dec's terms, size of M_pos's terms) for the given data and variables."""
    T, N, K, Tp = np.diag(tau), np.diag(nu), np.diag(k_h), np.diag(tau_p)
    S = 0.5 * (C.T @ K @ T - A.T @ C.T @ N)
    R = T + 0.5 * (N @ C @ B + B.T @ C.T @ N)
    PA = P @ A
    Md = np.block([[PA + PA.T, P @ B + S], [(P @ B + S).T, -R]])
    X = -0.5 * C.T @ (N + K @ Tp)
    Mp = np.block([[P, X], [X.T, 0.5 * N @ np.diag(1.0 / k_h) + Tp]])
    sd = 2 * np.linalg.norm(P) * (np.linalg.norm(A) + np.linalg.norm(B)) + 2 * np.linalg.norm(S) + np.linalg.norm(R)
    sp = np.linalg.norm(P) + 2 * np.linalg.norm(X) + np.linalg.norm(np.diag(Mp)[-len(tau):])
    return 0.5 * (Md + Md.T), 0.5 * (Mp + Mp.T), float(sd), float(sp)


@dataclass(frozen=True)
class LMICheck:
    """Float64 eigenvalues of the two LMI matrices, with the round-off level they must clear."""

    decrease_max_eig: float
    positivity_min_eig: float
    P_min_eig: float
    tol_decrease: float
    tol_positivity: float
    decrease_rel: float  # max eig / size of the terms (a residual relative to the data's norms)
    positivity_rel: float

    @property
    def passed(self) -> bool:
        return self.decrease_max_eig < -self.tol_decrease and self.positivity_min_eig > self.tol_positivity


def check(Md: np.ndarray, Mp: np.ndarray, sd: float, sp: float, P: np.ndarray) -> LMICheck:
    dmax = float(np.linalg.eigvalsh(Md)[-1])
    pmin = float(np.linalg.eigvalsh(Mp)[0])
    td = 100.0 * Md.shape[0] * _EPS * sd
    tp = 100.0 * Mp.shape[0] * _EPS * sp
    return LMICheck(dmax, pmin, float(np.linalg.eigvalsh(P)[0]), td, tp, dmax / max(sd, 1e-300), pmin / max(sp, 1e-300))


@dataclass(frozen=True)
class ContinuousLyapunov:
    P_hat: np.ndarray  # scaled, normalized coordinates
    tau_p: np.ndarray  # tau' (normalized)
    t: float
    status: str
    scaled: LMICheck  # the decision
    original: LMICheck  # the same matrices in the plant's own coordinates and time (reported)
    P: np.ndarray  # original coordinates: W = x^T P x - u^T N C x + u^T N K^-1 u / 2
    nu: np.ndarray  # original units (s)


FULL_SDP_MAX_STATES = 12  # beyond this the full SDP in P is slow; the Riccati segment is used


def _riccati_pair(A, B, C, k_h, tau, nu) -> tuple[np.ndarray, np.ndarray, float] | None:
    """(P_min, P_max, eps): the extreme solutions of PA + A'P + (PB + S) R^-1 (PB + S)' + eps I = 0.

    Every P on the segment between them satisfies the decrease LMI with margin eps (the Riccati
    operator is matrix-convex in P); None when no eps of the tried sizes gives both."""
    from scipy.linalg import solve_continuous_are

    T, N, K = np.diag(tau), np.diag(nu), np.diag(k_h)
    S = 0.5 * (C.T @ K @ T - A.T @ C.T @ N)
    R = T + 0.5 * (N @ C @ B + B.T @ C.T @ N)
    n = A.shape[0]
    rmin = float(np.linalg.eigvalsh(0.5 * (R + R.T))[0])
    if not rmin > 0:
        return None
    decay = float(np.min(-np.linalg.eigvals(A).real))
    # shift A by alpha: then PA + A'P + ... <= -2 alpha P - eps I, a decrease relative to W itself
    # (a margin eps I alone is negligible next to a P of size 1e5)
    for alpha, rel in ((0.3, 1e-3), (0.1, 1e-5), (0.01, 1e-7), (0.0, 1e-7)):
        eps = rel * rmin
        As = A + alpha * decay * np.eye(n)
        try:
            Pmin = -solve_continuous_are(As, B, -eps * np.eye(n), R, s=-S)
            Pmax = solve_continuous_are(-As, B, -eps * np.eye(n), R, s=S)
        except (np.linalg.LinAlgError, ValueError):
            continue
        Pmin, Pmax = 0.5 * (Pmin + Pmin.T), 0.5 * (Pmax + Pmax.T)
        if np.all(np.isfinite(Pmin)) and np.all(np.isfinite(Pmax)):
            return Pmin, Pmax, eps
    return None


def riccati_congruence(A, B, C, k_h, tau, nu) -> np.ndarray | None:
    """L with P0 = L L^T, P0 a solution of the decrease LMI from the Riccati equation (KYP), or None.

    The LMI's solutions can be ~1e6 x the multipliers (slow, lightly damped modes far below w0);
    solved in the coordinates x = L^-T x~, where P0 becomes I, the conic problem is well scaled."""
    pair = _riccati_pair(A, B, C, k_h, tau, nu)
    if pair is None:
        return None
    try:
        return np.linalg.cholesky(0.5 * (pair[0] + pair[1]))
    except np.linalg.LinAlgError:
        return None


def _segment(data: LoopData, k_h, tau, nu_hat):
    """P = P_max of the Riccati pair (the largest solution: best for positivity; it satisfies the
    decrease LMI with the margin of the shifted equation) and tau' maximizing lambda_min(M_pos),
    by a derivative-free search over log tau' (m unknowns; the result is checked afterwards like
    any other). None when the Riccati pair does not exist."""
    from scipy.optimize import minimize

    pair = _riccati_pair(data.A, data.B, data.C, k_h, tau, nu_hat)
    if pair is None:
        return None
    P = pair[1]
    m = data.m
    C, N, K = data.C, np.diag(nu_hat), np.diag(k_h)

    def mpos(tp: np.ndarray) -> np.ndarray:
        X = -0.5 * C.T @ (N + K @ np.diag(tp))
        return np.block([[P, X], [X.T, 0.5 * N @ np.diag(1.0 / k_h) + np.diag(tp)]])

    sc = max(np.linalg.norm(P), 1e-300)

    def f(u: np.ndarray) -> float:
        return -float(np.linalg.eigvalsh(mpos(np.exp(u)))[0]) / sc

    base = np.log(np.maximum(0.5 * nu_hat / k_h, 1e-12))
    best = min((minimize(f, base + sh, method="Nelder-Mead", options={"xatol": 1e-6, "fatol": 1e-14, "maxiter": 400 * m})
                for sh in (0.0, -6.0)), key=lambda r: r.fun)
    tp = np.exp(best.x)
    t0 = float(np.linalg.eigvalsh(mpos(np.zeros(m)))[0])
    if t0 > -best.fun * sc:
        tp = np.zeros(m)
    return P, tp, float(np.linalg.eigvalsh(mpos(tp))[0]), "riccati P_max, tau' by Nelder-Mead"


def solve(data: LoopData, k_h: np.ndarray, tau: np.ndarray, nu_hat: np.ndarray) -> ContinuousLyapunov:
    """Maximize t with -M_dec >= t I and M_pos >= t I over (P, tau'), then check both independently."""
    n, m = data.n, data.m
    if n > FULL_SDP_MAX_STATES:
        seg = _segment(data, k_h, tau, nu_hat)
        if seg is not None:
            return _finish(data, k_h, tau, nu_hat, seg[0], seg[1], seg[2], seg[3])
    A, B, C = data.A, data.B, data.C
    L = riccati_congruence(A, B, C, k_h, tau, nu_hat)
    if L is not None:  # x = L^-T x~
        LiT = np.linalg.inv(L).T
        A, B, C = L.T @ A @ LiT, L.T @ B, C @ LiT
    T, N, K = np.diag(tau), np.diag(nu_hat), np.diag(k_h)
    S = 0.5 * (C.T @ K @ T - A.T @ C.T @ N)
    R = T + 0.5 * (N @ C @ B + B.T @ C.T @ N)
    basis = sym_basis(n)
    nb = basis.shape[0]
    Zmm, Znm = np.zeros((m, m)), np.zeros((n, m))
    Fd, Fp = [], []
    for Sb in basis:
        SA = Sb @ A
        Fd.append(-np.block([[SA + SA.T, Sb @ B], [(Sb @ B).T, Zmm]]))
        Fp.append(np.block([[Sb, Znm], [Znm.T, Zmm]]))
    for i in range(m):
        Ei = np.zeros((m, m))
        Ei[i, i] = 1.0
        Fd.append(np.zeros((n + m, n + m)))
        X = -0.5 * C.T @ K @ Ei
        Fp.append(np.block([[np.zeros((n, n)), X], [X.T, Ei]]))
    F0d = -np.block([[np.zeros((n, n)), S], [S.T, -R]])
    X0 = -0.5 * C.T @ N
    F0p = np.block([[np.zeros((n, n)), X0], [X0.T, 0.5 * N @ np.diag(1.0 / k_h)]])
    blocks = [LMIBlock(F0d, np.array(Fd)), LMIBlock(F0p, np.array(Fp))]
    lower = np.concatenate([np.full(nb, -np.inf), np.zeros(m)])
    upper = np.full(nb + m, np.inf)
    sol = maximize_margin(blocks, lower, upper, t_max=1.0)
    P_hat = np.einsum("k,kij->ij", sol.v[:nb], basis)
    if L is not None:
        P_hat = L @ P_hat @ L.T
        P_hat = 0.5 * (P_hat + P_hat.T)
    tau_p = np.clip(sol.v[nb:], 0.0, None)
    out = _finish(data, k_h, tau, nu_hat, P_hat, tau_p, sol.t, sol.status)
    if not out.scaled.passed:  # the full SDP did not clear its checks: try the Riccati segment
        seg = _segment(data, k_h, tau, nu_hat)
        if seg is not None:
            alt = _finish(data, k_h, tau, nu_hat, seg[0], seg[1], seg[2], seg[3])
            if alt.scaled.passed:
                return alt
    return out


def _finish(data: LoopData, k_h, tau, nu_hat, P_hat, tau_p, t, status) -> ContinuousLyapunov:
    """Independent float64 checks of (P_hat, tau') and the map back to the plant's coordinates.

    The decision is taken in the coordinates x^ = L^T x where P_hat = L L^T becomes I (a congruence
    of both LMI matrices: same inertia), whose terms are O(1); when P_hat is not positive definite
    the scaled modal coordinates are used (and the positivity check fails there anyway)."""
    scaled = check(*lmi_matrices(data.A, data.B, data.C, k_h, tau, nu_hat, P_hat, tau_p), P_hat)
    try:
        L = np.linalg.cholesky(P_hat)
    except np.linalg.LinAlgError:
        L = None
    if L is not None:
        LiT = np.linalg.inv(L).T
        At, Bt, Ct = L.T @ data.A @ LiT, L.T @ data.B, data.C @ LiT
        Pt = np.linalg.solve(L, np.linalg.solve(L, P_hat).T)
        scaled = check(*lmi_matrices(At, Bt, Ct, k_h, tau, nu_hat, 0.5 * (Pt + Pt.T), tau_p), P_hat)
    # original coordinates and time: P = Tinv^T P_hat Tinv / w0, nu = nu_hat / w0, tau' = tau'_hat / w0
    w0, Ti = data.w0, data.Tinv
    P = Ti.T @ P_hat @ Ti / w0
    P = 0.5 * (P + P.T)
    nu = nu_hat / w0
    ss = data.ss
    original = check(*lmi_matrices(ss.A, ss.B, ss.C, k_h, tau, nu, P, tau_p / w0), P)
    return ContinuousLyapunov(P_hat, tau_p, t, status, scaled, original, P, nu)


def storage(P: np.ndarray, C: np.ndarray, k_h: np.ndarray, nu: np.ndarray, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """W(x, u) = x^T P x - u^T N C x + u^T N K^-1 u / 2 for rows of x (N, n) and u (N, m)."""
    e = x @ C.T
    return np.einsum("ki,ij,kj->k", x, P, x) - np.sum(u * nu * e, axis=1) + 0.5 * np.sum(nu / k_h * u * u, axis=1)
