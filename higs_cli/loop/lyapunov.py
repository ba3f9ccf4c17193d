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


def lmi_forms(A, B, C, k_h, tau, nu, P, tau_p) -> tuple[np.ndarray, np.ndarray]:
    """(M_dec, M_pos) for the given data and variables (float arrays, or object arrays of mpmath numbers)."""
    T, N, K, Tp = np.diag(tau), np.diag(nu), np.diag(k_h), np.diag(tau_p)
    S = 0.5 * (C.T @ K @ T - A.T @ C.T @ N)
    R = T + 0.5 * (N @ C @ B + B.T @ C.T @ N)
    PA = P @ A
    Md = np.block([[PA + PA.T, P @ B + S], [(P @ B + S).T, -R]])
    X = -0.5 * C.T @ (N + K @ Tp)
    Mp = np.block([[P, X], [X.T, 0.5 * N @ np.diag(1 / k_h) + Tp]])
    return 0.5 * (Md + Md.T), 0.5 * (Mp + Mp.T)


def lmi_matrices(A, B, C, k_h, tau, nu, P, tau_p) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(M_dec, M_pos, size of M_dec's terms, size of M_pos's terms) for the given data and variables."""
    Md, Mp = lmi_forms(A, B, C, k_h, tau, nu, P, tau_p)
    T, N, K = np.diag(tau), np.diag(nu), np.diag(k_h)
    S = 0.5 * (C.T @ K @ T - A.T @ C.T @ N)
    R = T + 0.5 * (N @ C @ B + B.T @ C.T @ N)
    X = -0.5 * C.T @ (N + K @ np.diag(tau_p))
    sd = 2 * np.linalg.norm(P) * (np.linalg.norm(A) + np.linalg.norm(B)) + 2 * np.linalg.norm(S) + np.linalg.norm(R)
    sp = np.linalg.norm(P) + 2 * np.linalg.norm(X) + np.linalg.norm(np.diag(Mp)[-len(tau):])
    return Md, Mp, float(sd), float(sp)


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


def _cholesky(P: np.ndarray) -> np.ndarray | None:
    try:
        return np.linalg.cholesky(0.5 * (P + P.T))
    except np.linalg.LinAlgError:
        return None


def _tau_p_for(data: LoopData, k_h, nu_hat, P: np.ndarray, label: str):
    """tau' maximizing lambda_min(M_pos) for a fixed P, by a derivative-free search over log tau'
    (m unknowns; the result is checked afterwards like any other)."""
    from scipy.optimize import minimize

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
    return P, tp, float(np.linalg.eigvalsh(mpos(tp))[0]), f"riccati {label}, tau' by Nelder-Mead"


def _sdp(data: LoopData, k_h, tau, nu_hat, L: np.ndarray | None) -> ContinuousLyapunov:
    """Maximize t with -M_dec >= t I and M_pos >= t I over (P, tau') in the coordinates x = L^-T x~."""
    n, m = data.n, data.m
    A, B, C = data.A, data.B, data.C
    if L is not None:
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
    return _finish(data, k_h, tau, nu_hat, P_hat, tau_p, sol.t, sol.status)


def _split(W: np.ndarray, rel: float) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal bases (kept, dropped) of the eigenvectors of a Gramian above / below rel * max."""
    lam, V = np.linalg.eigh(0.5 * (W + W.T))
    keep = lam > rel * max(float(lam[-1]), 1e-300)
    return V[:, keep], V[:, ~keep]


def _kalman_candidates(data: LoopData, k_h, tau, nu_hat, rel: float = 1e-9):
    """P for a non-minimal or nearly non-minimal plant, built from its minimal part.

    Orthonormal bases from the Gramians split x into (x_co, x_cu, x_u): controllable and observable,
    controllable and (numerically) unobservable, (numerically) uncontrollable. In those coordinates
    A = [[A_co, ~0, *], [*, A_cu, *], [~0, ~0, A_u]], and with P_co from the Riccati equation of the
    minimal part, X_cu, X_u Lyapunov matrices of A_cu, A_u (X A + A'X = -I), the candidate
    P = blkdiag(P_co, delta X_cu, lam X_u) satisfies the decrease LMI for delta small and lam large
    (Schur complements: the x_cu couplings scale with delta, the x_u ones do not grow with lam).
    Yields (P, label) for a few (delta, lam); each is then checked like any other candidate."""
    from scipy.linalg import solve_continuous_lyapunov

    A, B, C = data.A, data.B, data.C
    Wc = solve_continuous_lyapunov(A, -B @ B.T)
    Vc, Vu = _split(Wc, rel)
    if Vc.shape[1] == 0:
        return
    Ac, Cc = Vc.T @ A @ Vc, C @ Vc
    Wo = solve_continuous_lyapunov(Ac.T, -Cc.T @ Cc)
    Wco, Wcu = _split(Wo, rel)
    if Vu.shape[1] == 0 and Wcu.shape[1] == 0:
        return  # minimal at this tolerance: nothing to reduce
    Q = np.hstack([Vc @ Wco, Vc @ Wcu, Vu])  # orthonormal
    n1, n2 = Wco.shape[1], Wcu.shape[1]
    Aq, Bq, Cq = Q.T @ A @ Q, Q.T @ B, C @ Q
    pair = _riccati_pair(Aq[:n1, :n1], Bq[:n1], Cq[:, :n1], k_h, tau, nu_hat)
    if pair is None:
        return
    P1 = 0.5 * (pair[0] + pair[1])
    size = max(float(np.linalg.norm(P1)), 1e-300)
    X2 = solve_continuous_lyapunov(Aq[n1:n1 + n2, n1:n1 + n2].T, -np.eye(n2)) if n2 else np.zeros((0, 0))
    X3 = solve_continuous_lyapunov(Aq[n1 + n2:, n1 + n2:].T, -np.eye(Aq.shape[0] - n1 - n2)) \
        if Aq.shape[0] > n1 + n2 else np.zeros((0, 0))
    fs = 10.0 ** -np.arange(2, 13, 2)
    for fd, fl in sorted(((a, b) for a in (fs if n2 else fs[:1]) for b in (fs if X3.size else fs[:1])),
                         key=lambda p: -p[0] * p[1]):  # the least spread P first
        Pq = np.zeros_like(Aq)
        Pq[:n1, :n1] = P1
        if n2:
            Pq[n1:n1 + n2, n1:n1 + n2] = fd * size * X2 / max(np.linalg.norm(X2), 1e-300)
        if X3.size:
            Pq[n1 + n2:, n1 + n2:] = size * X3 / (fl * max(np.linalg.norm(X3), 1e-300))
        P = Q @ Pq @ Q.T
        yield 0.5 * (P + P.T), f"minimal part (co {n1}, unobservable {n2}, uncontrollable {Aq.shape[0] - n1 - n2})"


def solve(data: LoopData, k_h: np.ndarray, tau: np.ndarray, nu_hat: np.ndarray) -> ContinuousLyapunov:
    """P and tau' for fixed multipliers, each candidate checked independently; the first that passes.

    Candidates, in order: the full SDP (up to FULL_SDP_MAX_STATES states) in the coordinates where
    the Riccati midpoint, then the smallest Riccati solution P_min, is the identity, then in the
    scaled modal coordinates; then P = P_max and P = P_min themselves with tau' searched. P_min (the
    stabilizing solution) exists whenever A is Hurwitz and Z is SPR; P_max needs (-A, B)
    stabilizable, so for non-minimal or nearly non-minimal plants (an uncontrollable mode, two
    modes 1e-10 apart) it is huge or absent and only the P_min candidates succeed. Last, P built
    from the plant's minimal part (:func:`_kalman_candidates`)."""
    pair = _riccati_pair(data.A, data.B, data.C, k_h, tau, nu_hat)
    tried: list[ContinuousLyapunov] = []
    if data.n <= FULL_SDP_MAX_STATES or pair is None:
        congruences = [] if pair is None else [_cholesky(0.5 * (pair[0] + pair[1])), _cholesky(pair[0])]
        for L in [c for c in congruences if c is not None] + [None]:
            out = _sdp(data, k_h, tau, nu_hat, L)
            if out.scaled.passed:
                return out
            tried.append(out)
    if pair is not None:
        for P, label in ((pair[1], "P_max"), (pair[0], "P_min")):
            seg = _tau_p_for(data, k_h, nu_hat, P, label)
            out = _finish(data, k_h, tau, nu_hat, *seg)
            if out.scaled.passed:
                return out
            tried.append(out)
    for P, label in _kalman_candidates(data, k_h, tau, nu_hat):
        out = _finish(data, k_h, tau, nu_hat, *_tau_p_for(data, k_h, nu_hat, P, label))
        if out.scaled.passed:
            return out
    return tried[0]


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
