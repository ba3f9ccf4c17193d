"""Frequency-test candidates from the modal structure: no 2n eigenvalue problem.

The even pencil of :func:`higs_cli.ni.bands.pencil_candidates` (size 2n + m, a QZ of O((2n)^3) work)
lists the w where det H(w) = 0, H(w) = j(G(jw) - G(jw)^*). Its purpose in the scan is completeness:
with a test point between any two consecutive candidates, no sign change of lambda_min(H) is missed.
When A has a well-conditioned real modal basis (:func:`higs_cli.ni.scaling.modal_coordinates`, one
1x1 or 2x2 block per pole or pole pair; exactly so for a block-diagonal plant) the same guarantee
comes from a covering of the frequency axis by intervals on each of which lambda_min(H) provably
keeps its sign, built from the partial fractions of G.

Per pole lambda_i = -sigma_i + j omega_i with residue R_i (G = D + sum_i R_i / (s - lambda_i)),
with z = jw - lambda_i = sigma_i + j delta_i, delta_i = w - omega_i::

    H(w) = j(D - D^T) + sum_i (sigma_i S_i + delta_i P_i) / (sigma_i^2 + delta_i^2),
    P_i = R_i + R_i^*,  S_i = j (R_i - R_i^*)   (both Hermitian),
    ||dH/dw|| <= sum_i ||P_i|| / (sigma_i^2 + delta_i^2) + 2 sigma_i ||S_i|| / (sigma_i^2 + delta_i^2)^(3/2).

Each bound is decreasing in |delta_i|, so on an interval it is bounded by its value at the interval's
nearest point to omega_i: an O(n) bound L per interval. By Weyl's inequality |lambda_min(H(w)) -
lambda_min(H(c))| <= L |w - c|, so an interval whose midpoint value exceeds L times its half-width
(plus the evaluation's round-off, below) has no sign change. Intervals that are not cleared are
bisected; the few that reach a width of ``RTOL`` relative are the candidates (each sign change and
each touching point of lambda_min lies in one). An NI mode (j R_i >= 0) has P_i = 0, so its bound is
O(sigma_i), as small as its contribution: the covering stays short for lightly damped plants.

Round-off: the residues carry the error of the modal basis (``kappa`` eps cond per pole) and the
off-block part E of T^-1 A T (zero for a block-diagonal plant) moves G by at most
||Z|| ||E|| ||X|| / (1 - ||E|| ||(jwI - Lambda)^-1||) (first order, checked to be < 1/2, else no
covering is attempted); both bounds, taken over the interval like L, enter the clearing rule. An
interval on which lambda_min stays within that round-off of zero is not a crossing the data decide:
it yields a candidate only when it is narrow (the neighbourhood of a sign change or touching
point), not when it spans a band of the axis (between lossless modes, where H vanishes identically).

Each evaluation is O(n m^2) work (no n x n matrix per frequency); the modal basis itself is the one
O(n^3) step, shared with the rest of certify.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from higs_cli.ni.scaling import Coordinates
from higs_cli.plant import StateSpace

_EPS = np.finfo(float).eps

RTOL = 1e-10  # an interval narrower than this (relative) that is not cleared gives a candidate
FLAT_WIDTH = 1e-6  # a within-round-off interval wider than this (relative) gives none
MAX_EVALUATIONS = 10_000  # beyond this many the covering gives up (the pencil is used); real models need < 1000
MAX_LEVELS = 80
# the covered range starts as the scan's test grid (1e-3 x the smallest pole to 1e3 x the largest) and
# is widened a decade at a time until the expansion at 0 (at infinity) shows that lambda_min keeps its
# sign beyond it (:func:`_tail_definite`), at most this factor beyond the poles
RANGE_LIMIT = 1e15
UNDAMPED_ZETA = 1e-12  # as in the scan: such poles are excluded, 1e-7 relative on each side
UNDAMPED_GAP = 1e-7
_CHUNK = 512  # intervals per vectorized batch (a few (chunk, n) work arrays)
SERIES_TERMS = 6  # terms of the expansions at 0 and infinity used for the bound far from the poles


@dataclass(frozen=True)
class PartialFractions:
    """G(jw) = D + sum_i R_i / (jw - lambda_i) in the Hermitian pieces H needs (see module docstring)."""

    sigma: np.ndarray  # -Re lambda_i (n,)
    omega: np.ndarray  # Im lambda_i (n,)
    P: np.ndarray  # (n, p, p) R_i + R_i^*
    S: np.ndarray  # (n, p, p) j (R_i - R_i^*)
    HD: np.ndarray  # (p, p) j (D - D^T)
    nP: np.ndarray  # ||P_i||_F, ||S_i||_F, ||R_i||_F (n,)
    nS: np.ndarray
    nR: np.ndarray
    err_rel: np.ndarray  # relative error of R_i (n,)
    bx: np.ndarray  # ||v_i|| ||w_i^T B_k||, ||C_k v_i|| ||w_i|| (n,): the solves' norms per pole
    cz: np.ndarray
    off: np.ndarray | None  # (K, K) ||E_kl||_F, the off-block part of T^-1 A T by blocks (None: exactly 0)
    block: np.ndarray  # the block of each pole (n,)
    kblk: np.ndarray  # ||v_i|| ||w_i|| (n,): the resolvent's norm is <= max_i kblk_i / |jw - lambda_i|
    lam: np.ndarray  # the poles (n,)
    T_hi: np.ndarray  # ||T_k||_F (K,): H(w) = H_D + sum_k T_k / w^(k+1) above every pole
    U_lo: np.ndarray  # ||U_k||_F (K,): H(w) = sum_k U_k w^k below every pole (no pole at 0; U_0 holds H_D)
    series: tuple  # (T_k matrices, their round-off radii, U_k matrices, radii)
    split: np.ndarray  # (4, n, p * p): S_i^+, S_i^-, P_i^+, P_i^- (S_i = S_i^+ - S_i^-, both PSD; so P_i)


NO_STRUCTURE = "no block-diagonal A and no well-conditioned modal basis"
MAX_BLOCK = 64  # a block-diagonal A is used as it is when no block is larger (else its modal basis)
COND_MAX = 1e8  # per block, the eigenvector matrix's condition number (as the modal basis's limit)


def partial_fractions(ss: StateSpace, co: Coordinates | None) -> PartialFractions | None:
    """The poles and residues of G, block by block.

    Parameters
    ----------
    ss : StateSpace
        The plant as given.
    co : Coordinates or None
        Its real modal coordinates (:func:`higs_cli.ni.scaling.modal_coordinates`), used when A is not
        block diagonal.

    Returns
    -------
    PartialFractions or None
        From the diagonal blocks of A itself when A is block diagonal with blocks of at most
        ``MAX_BLOCK`` states (:func:`higs_cli.lti.structure.diagonal_blocks`: exact, no n x n
        eigenproblem, no off-block error), else from the blocks of T^-1 A T with the off-block part
        kept as an error term; None without either (a dense A with defective or ill-conditioned
        eigenvectors, or a block whose eigenvector matrix has cond > ``COND_MAX``).
    """
    from higs_cli.lti.structure import block_indices, diagonal_blocks

    n = ss.n_states
    if n == 0:
        return None
    ncomp, label = diagonal_blocks(ss.A)
    blocks = block_indices(label) if ncomp > 1 else []
    if blocks and max(b.size for b in blocks) <= MAX_BLOCK:
        Am, Bm, Cm, off = ss.A, ss.B, ss.C, None
    elif co is not None and co.kind == "modal":
        Am, Bm, Cm = co.transform(ss.A, ss.B, ss.C)
        blocks = [np.asarray(b) for b in co.blocks]
        mask = np.zeros((n, n), bool)
        for idx in blocks:
            mask[np.ix_(idx, idx)] = True
        # the off-block part block by block: coupling entries between two far-apart modes (large, in
        # (q, dq/dt) coordinates) do not count against a resonance that only sees its own block's
        K = len(blocks)
        lab = np.empty(n, np.int64)
        for k, idx in enumerate(blocks):
            lab[idx] = k
        E2 = np.where(mask, 0.0, Am) ** 2
        off = np.zeros((K, K))
        np.add.at(off, (lab[:, None], lab[None, :]), E2)
        off = np.sqrt(off)
    else:
        return None
    kappa = 100.0 * n
    lam_l, R_l, err_l, bx_l, cz_l, kb_l, blk_l = [], [], [], [], [], [], []
    blocks_of = {}
    for k, idx in enumerate(blocks):
        blocks_of.setdefault(idx.size, []).append(k)
    for size in sorted({b.size for b in blocks}):
        idx = np.stack([b for b in blocks if b.size == size])  # (K, size)
        Ak = Am[idx[:, :, None], idx[:, None, :]]  # (K, size, size)
        Bk = Bm[idx]  # (K, size, m)
        Ck = np.transpose(Cm[:, idx], (1, 0, 2))  # (K, p, size)
        lam, V = np.linalg.eig(Ak)
        try:
            W = np.linalg.inv(V)
        except np.linalg.LinAlgError:
            return None
        if not (np.all(np.isfinite(W)) and np.all(np.isfinite(lam))):
            return None
        with np.errstate(over="ignore", invalid="ignore"):  # a defective block: cond = inf, refused below
            cond = np.linalg.norm(V, axis=(1, 2)) * np.linalg.norm(W, axis=(1, 2))
        if not np.all(cond <= COND_MAX):
            return None
        for j in range(size):
            v = V[:, :, j]  # (K, size)
            w = W[:, j, :]  # (K, size)
            cv = np.einsum("kps,ks->kp", Ck, v)  # C_k v (K, p)
            wb = np.einsum("ks,ksm->km", w, Bk)  # w^T B_k (K, m)
            lam_l.append(lam[:, j])
            R_l.append(cv[:, :, None] * wb[:, None, :])
            err_l.append(kappa * _EPS * cond)
            nv, nw = np.linalg.norm(v, axis=1), np.linalg.norm(w, axis=1)
            bx_l.append(nv * np.linalg.norm(wb, axis=1))
            cz_l.append(np.linalg.norm(cv, axis=1) * nw)
            kb_l.append(nv * nw)
            blk_l.append(np.asarray(blocks_of[size]))
    lam = np.concatenate(lam_l)
    R = np.concatenate(R_l).astype(complex)
    Rh = np.conj(np.swapaxes(R, 1, 2))
    P, S = R + Rh, 1j * (R - Rh)
    D = np.asarray(ss.D, float)
    HD = 1j * (D - D.T)
    fro = lambda M: np.sqrt(np.sum(np.abs(M) ** 2, axis=(1, 2)))  # noqa: E731
    herm = lambda M: 1j * (M - np.conj(M.T))  # noqa: E731 - j(G - G^*) of one term of G
    # the expansions at infinity, G - D = sum_k (sum_i R_i lambda_i^k) / (jw)^(k+1), and at 0,
    # G = D - sum_k (sum_i R_i / lambda_i^(k+1)) (jw)^k: their Hermitian terms carry the cancellation
    # between poles (CB = 0 makes H fall as w^-3 although each pole's term falls as w^-1)
    nR = fro(R)
    mag = np.abs(lam)
    Tm = np.stack([herm(np.einsum("i,ipq->pq", lam ** k, R) / 1j ** (k + 1)) for k in range(SERIES_TERMS)])
    Tr = np.array([2.0 * kappa * _EPS * np.sum(nR * mag ** k) for k in range(SERIES_TERMS)])
    lam_nz = np.where(lam != 0, lam, np.inf)
    Um = np.stack([herm(-np.einsum("i,ipq->pq", lam_nz ** -(k + 1), R) * 1j ** k) for k in range(SERIES_TERMS)])
    Um[0] = Um[0] + HD
    Ur = np.array([2.0 * kappa * _EPS * np.sum(nR / np.where(mag > 0, mag, np.inf) ** (k + 1))
                   for k in range(SERIES_TERMS)])
    Ur[0] += 4.0 * _EPS * np.linalg.norm(HD)
    T_hi, U_lo = np.linalg.norm(Tm, axis=(1, 2)), np.linalg.norm(Um, axis=(1, 2))
    def parts(M):  # M = M^+ - M^-, both PSD, from the eigen-decomposition of each (p x p) M_i
        e, U = np.linalg.eigh(0.5 * (M + np.conj(np.swapaxes(M, 1, 2))))
        pos = (U * np.maximum(e, 0.0)[:, None, :]) @ np.conj(np.swapaxes(U, 1, 2))
        neg = (U * np.maximum(-e, 0.0)[:, None, :]) @ np.conj(np.swapaxes(U, 1, 2))
        return pos.reshape(n, -1), neg.reshape(n, -1)

    split = np.stack(parts(S) + parts(P))
    return PartialFractions(-lam.real, lam.imag, P, S, HD, fro(P), fro(S), fro(R), np.concatenate(err_l),
                            np.concatenate(bx_l), np.concatenate(cz_l), off, np.concatenate(blk_l), np.concatenate(kb_l), lam, T_hi, U_lo,
                            (Tm, Tr, Um, Ur), split)


def _enclosure(pf: PartialFractions, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lambda_min(M_lo), lambda_min(M_hi)) with M_lo <= H(w) <= M_hi (Loewner order) for all w in [a, b].

    Each pole's term is f(w) S_i + g(w) P_i with f = sigma / (sigma^2 + delta^2) and g = delta / (sigma^2 +
    delta^2); with S_i = S^+ - S^- (both PSD), f S_i >= f_min S^+ - f_max S^- on the interval, and so
    for g P_i: the enclosure needs no derivative, and a PSD term (an NI mode) only ever lowers M_lo in
    its own direction. By Weyl, lambda_min(H(w)) lies in [lambda_min(M_lo), lambda_min(M_hi)]."""
    om, sg = pf.omega[None, :], pf.sigma[None, :]
    da, db = a[:, None] - om, b[:, None] - om  # delta at the two ends, da < db
    inside = (da <= 0) & (db >= 0)
    dmin = np.where(inside, 0.0, np.minimum(np.abs(da), np.abs(db)))
    dmax = np.maximum(np.abs(da), np.abs(db))
    with np.errstate(divide="ignore", invalid="ignore"):
        f_max = np.where(sg > 0, sg / (sg ** 2 + dmin ** 2), 0.0)
        f_min = np.where(sg > 0, sg / (sg ** 2 + dmax ** 2), 0.0)
        ga, gb = da / (sg ** 2 + da ** 2), db / (sg ** 2 + db ** 2)
        # g is odd with its extremes -+1 / (2 sigma) at delta = -+sigma
        peak = np.where(sg > 0, 0.5 / sg, np.inf)
        g_min = np.where((da <= -sg) & (-sg <= db) & (sg > 0), -peak, np.minimum(ga, gb))
        g_max = np.where((da <= sg) & (sg <= db) & (sg > 0), peak, np.maximum(ga, gb))
    p = pf.HD.shape[0]
    Sp, Sm, Pp, Pm = pf.split
    lo = (f_min @ Sp - f_max @ Sm + g_min @ Pp - g_max @ Pm).reshape(-1, p, p) + pf.HD[None]
    hi = (f_max @ Sp - f_min @ Sm + g_max @ Pp - g_min @ Pm).reshape(-1, p, p) + pf.HD[None]
    out = []
    for M in (lo, hi):
        M = 0.5 * (M + np.conj(np.swapaxes(M, 1, 2)))
        fin = np.all(np.isfinite(M), axis=(1, 2))
        M[~fin] = 0.0
        e = np.linalg.eigvalsh(M)[:, 0]
        e[~fin] = np.nan
        out.append(e)
    return out[0], out[1]


def lam_min(pf: PartialFractions, w: np.ndarray) -> np.ndarray:
    """lambda_min(H(w)) from the partial fractions, (nf,)."""
    d = w[:, None] - pf.omega[None, :]
    den = pf.sigma[None, :] ** 2 + d ** 2
    p = pf.HD.shape[0]
    Hs = ((pf.sigma[None, :] / den) @ pf.S.reshape(-1, p * p) + (d / den) @ pf.P.reshape(-1, p * p)).reshape(-1, p, p)
    Hs = Hs + pf.HD[None]
    Hs = 0.5 * (Hs + np.conj(np.swapaxes(Hs, 1, 2)))
    return np.linalg.eigvalsh(Hs)[:, 0]


def _interval_bounds(pf: PartialFractions, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(L, round-off, resolvent factor) on each interval [a, b]: sup of ||dH/dw||, of the evaluation's
    error bound and of ||E|| ||(jwI - Lambda)^-1||, each from the per-pole terms at their nearest point."""
    om, sg = pf.omega[None, :], pf.sigma[None, :]
    dmin = np.where((a[:, None] <= om) & (om <= b[:, None]), 0.0,
                    np.minimum(np.abs(a[:, None] - om), np.abs(b[:, None] - om)))
    q = sg ** 2 + dmin ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.sqrt(q)
        L = (pf.nP[None, :] / q + 2.0 * sg * pf.nS[None, :] / (q * r)).sum(axis=1)
        # |(sigma S + delta P) / (sigma^2 + delta^2)| <= sqrt(2) (|S| + |P|) / |z|: a relative error of
        # the residue moves each term by at most that times err_rel
        e_res = (np.sqrt(2.0) * pf.err_rel * (pf.nS + pf.nP)[None, :] / r).sum(axis=1)
        if pf.off is None:
            res = np.zeros(a.size)
            e_off = 0.0
        else:
            # per block k: ||X_k|| <= sum_i ||v_i|| ||w_i^T B_k|| / |z_i|, ||Z_k|| likewise, ||(jwI - A_k)^-1||
            # <= sum_i ||v_i|| ||w_i|| / |z_i|; dG = Z E X to first order, sum_kl ||Z_k|| ||E_kl|| ||X_l||,
            # valid while ||(jwI - Lambda)^-1 E|| < 1 (block row sums)
            K = pf.off.shape[0]
            xk, zk, rk = (np.zeros((a.size, K)) for _ in range(3))
            for acc, val in ((xk, pf.bx), (zk, pf.cz), (rk, pf.kblk)):
                np.add.at(acc.T, pf.block, (val[None, :] / r).T)
            res = np.max(rk * pf.off.sum(axis=1)[None, :], axis=1)
            e_off = np.where(res < 0.5, 2.0 * np.sum(zk * (xk @ pf.off.T), axis=1) / (1.0 - np.minimum(res, 0.5)), np.inf)
    # far above (below) every pole the expansion at infinity (at 0) bounds dH/dw with the cancellation
    # between poles: sum_k (k + 1) ||T_k|| / w^(k+2) plus the remainder of each pole's geometric series
    # (both decreasing in w, so taken at a), resp. sum_k k ||U_k|| w^(k-1) plus remainders (at b)
    mag = np.abs(pf.lam)[None, :]
    K = SERIES_TERMS
    hi = a >= 2.0 * np.max(mag)
    if np.any(hi):
        w = a[hi][:, None]
        q = mag / w
        rem = (2.0 * pf.nR[None, :] * q ** K / w ** 2 * (K / (1 - q) + 1 / (1 - q) ** 2)).sum(axis=1)
        ser = sum((k + 1) * pf.T_hi[k] / w[:, 0] ** (k + 2) for k in range(K))
        L[hi] = np.minimum(L[hi], ser + rem)
    lo = b <= 0.5 * np.min(mag)
    if np.any(lo):
        w = b[lo][:, None]
        q = w / mag
        rem = (2.0 * pf.nR[None, :] / mag ** 2 * (K * q ** (K - 1) / (1 - q) + q ** K / (1 - q) ** 2)).sum(axis=1)
        ser = sum(k * pf.U_lo[k] * w[:, 0] ** (k - 1) for k in range(1, K))
        L[lo] = np.minimum(L[lo], ser + rem)
    bad = ~np.isfinite(L)
    L[bad] = np.inf
    return L, e_res + e_off + 4.0 * _EPS * np.linalg.norm(pf.HD), res


def _tail_definite(pf: PartialFractions, W: float, high: bool) -> bool:
    """Does lambda_min(H) keep one sign on [W, inf) (``high``) or on (0, W]?

    Above every pole H(w) = H_D + sum_k T_k w^-(k+1) + r(w), below every pole H(w) = sum_k U_k w^k + r(w),
    each pole's remainder bounded by its geometric series. With t_j the first term whose norm exceeds
    its round-off radius (the terms before it taken as zero, their radii kept in the bound), H(w) /
    w^(power of t_j) is within eps_W of t_j on the whole tail; |lambda_min(t_j)| > eps_W decides the sign."""
    Tm, Tr, Um, Ur = pf.series
    mag = np.abs(pf.lam)
    K = SERIES_TERMS
    if high:
        q = mag / W
        if np.any(q >= 0.5):
            return False
        terms = [pf.HD] + list(Tm)
        radii = [4.0 * _EPS * np.linalg.norm(pf.HD)] + list(Tr)
        rem = float(np.sum(2.0 * pf.nR * q ** K / (W * (1 - q))))
        x = 1.0 / W  # term j carries x^j on the tail (x <= 1/W)
    else:
        if np.any(mag == 0):
            return False
        q = W / mag
        if np.any(q >= 0.5):
            return False
        terms, radii = list(Um), list(Ur)
        rem = float(np.sum(2.0 * pf.nR / mag * q ** K / (1 - q)))
        x = W
    if not all(np.all(np.isfinite(t)) for t in terms):
        return False  # a term overflowed (poles spanning many decades): no expansion bound
    norms = [float(np.linalg.norm(t)) for t in terms]
    j0 = next((j for j, (v, r) in enumerate(zip(norms, radii)) if v > r), None)
    if j0 is None:
        return False
    eps_w = (sum(norms[j] * x ** (j - j0) for j in range(j0 + 1, len(terms)))
             + sum(radii[j] * x ** (j - j0) for j in range(j0))
             + rem / x ** j0)
    lead = np.linalg.eigvalsh(0.5 * (terms[j0] + np.conj(terms[j0].T)))[0]
    return bool(abs(lead) > eps_w)


def covering_candidates(pf: PartialFractions) -> tuple[np.ndarray | None, str]:
    """The candidates of the frequency test from a covering of the axis (see the module docstring).

    Parameters
    ----------
    pf : PartialFractions
        The plant's poles and residues (:func:`partial_fractions`).

    Returns
    -------
    (ndarray or None, str)
        The positive w where lambda_min(j(G - G*)) may change sign or touch zero (sorted), and ""; or
        None and why the covering could not be completed (the caller then uses the even pencil).
    """
    mag = np.hypot(pf.sigma, pf.omega)
    top = max(float(np.max(mag)), 1e-300)
    nz = mag[mag > 1e-12 * top]
    if nz.size == 0:
        return None, "every pole at the origin"
    lo_pole, hi_pole = float(np.min(nz)), float(np.max(nz))
    lo, hi = 1e-3 * lo_pole, 1e3 * hi_pole
    while lo > lo_pole / RANGE_LIMIT and not _tail_definite(pf, lo, high=False):
        lo /= 10.0
    while hi < hi_pole * RANGE_LIMIT and not _tail_definite(pf, hi, high=True):
        hi *= 10.0
    damped = bool(np.any(pf.sigma > UNDAMPED_ZETA * mag))
    undamped = np.abs(pf.omega[(pf.omega > 0) & (pf.sigma <= UNDAMPED_ZETA * mag)])
    # break points: a safety net of 4 per decade, the mode frequencies, and gaps around undamped poles
    net = np.logspace(np.log10(lo), np.log10(hi), int(4 * np.log10(hi / lo)) + 2)
    modes = np.abs(pf.omega[(pf.omega > lo) & (pf.omega < hi)])
    pts = np.unique(np.concatenate([net, modes, undamped * (1 - UNDAMPED_GAP), undamped * (1 + UNDAMPED_GAP)]))
    a, b = pts[:-1], pts[1:]
    keep = np.ones(a.size, bool)
    for u in undamped:  # the gap around each undamped pole is not covered (nor sampled by the scan)
        keep &= ~((a >= u * (1 - 1.5 * UNDAMPED_GAP)) & (b <= u * (1 + 1.5 * UNDAMPED_GAP)))
    a, b = a[keep], b[keep]
    fa, fb, fk = [], [], []  # the final intervals: ends and kind (+1 / -1 cleared, 0 flat, 2 unresolved)
    used = 0
    for _ in range(MAX_LEVELS):
        if a.size == 0:
            break
        used += a.size
        if used > MAX_EVALUATIONS:
            return None, f"the covering needs more than {MAX_EVALUATIONS} evaluations"
        nxt_a, nxt_b = [], []
        for s0 in range(0, a.size, _CHUNK):
            aa, bb = a[s0:s0 + _CHUNK], b[s0:s0 + _CHUNK]
            c = np.sqrt(aa * bb)
            v = lam_min(pf, c)
            L, e, res = _interval_bounds(pf, aa, bb)
            if np.any(res >= 0.5) or not np.all(np.isfinite(v)):
                return None, "the off-block part of the modal form is not a small perturbation near a pole"
            V = L * (bb - c)  # the geometric midpoint is nearer to a
            elo, ehi = _enclosure(pf, aa, bb)
            pos = (v > V + 2.0 * e) | (elo > 2.0 * e)
            neg = (v < -(V + 2.0 * e)) | (ehi < -2.0 * e)
            cleared = pos | neg
            # within round-off throughout, with a round-off bound that bisecting would not lower (not an
            # interval next to a pole, where the bound over the interval is far above the midpoint's)
            e_mid = _interval_bounds(pf, c, c)[1]
            flat = ~cleared & (e <= 2.0 * e_mid) & (
                (np.abs(v) + V <= 4.0 * e) | ((np.abs(elo) <= 4.0 * e) & (np.abs(ehi) <= 4.0 * e)))
            small = ~cleared & ~flat & ((bb - aa) <= RTOL * c)
            done = cleared | flat | small
            fa.append(aa[done])
            fb.append(bb[done])
            fk.append(np.where(pos, 1, np.where(neg, -1, np.where(flat, 0, 2)))[done])
            split = ~done
            nxt_a += [aa[split], c[split]]
            nxt_b += [c[split], bb[split]]
        a, b = np.concatenate(nxt_a), np.concatenate(nxt_b)
    else:
        if a.size:
            return None, f"the covering is not complete after {MAX_LEVELS} bisections"
    order = np.argsort(np.concatenate(fa))
    fa, fb, fk = (np.concatenate(x)[order] for x in (fa, fb, fk))
    w = list(np.sqrt(fa * fb)[fk == 2])
    # runs of flat intervals (lambda_min within round-off of 0 throughout): a run between cleared
    # intervals of opposite sign holds a sign change the evaluation cannot place (its ends are the
    # candidates); a narrow run (a touching point or a sign change at round-off level) gives its middle;
    # a wide one with the same sign (or an end, or an undamped gap) beside it gives none: H vanishes
    # there (between lossless modes, far tails) and nothing is decided in it
    flat = fk == 0
    starts = np.flatnonzero(flat & ~np.concatenate([[False], flat[:-1]]))
    ends = np.flatnonzero(flat & ~np.concatenate([flat[1:], [False]]))
    for i, j in zip(starts, ends):
        a0, b0 = fa[i], fb[j]
        left = fk[i - 1] if i > 0 and fb[i - 1] == a0 else 0
        right = fk[j + 1] if j + 1 < fk.size and fa[j + 1] == b0 else 0
        mid = np.sqrt(a0 * b0)
        if left * right == -1:
            w += [a0, mid, b0]
        elif (b0 - a0) <= FLAT_WIDTH * mid:
            w.append(mid)
        elif damped and b0 >= 0.1 * lo_pole and a0 <= 10.0 * hi_pole:
            # H is at the round-off of its partial fractions over a stretch among damped poles: the
            # fractions cancel there (a heat chain's transfer between distant nodes), and only an
            # evaluation with less round-off (the pencil's) can locate sign changes in it
            return None, (f"j(G - G*) is within the round-off of its partial fractions over [{a0:.4g}, {b0:.4g}] "
                          "rad/s, among damped poles")
    w = np.sort(np.asarray(w, float))
    if w.size == 0:
        return w, ""
    # a sign change leaves a cluster of adjacent narrow intervals: keep each cluster's two ends
    brk = np.where(np.diff(w) > 1e3 * RTOL * w[1:])[0]
    first = np.concatenate([[0], brk + 1])
    last = np.concatenate([brk, [w.size - 1]])
    return np.unique(np.concatenate([w[first], w[last]])), ""


def structured_candidates(ss: StateSpace, co: Coordinates | None) -> tuple[np.ndarray | None, str]:
    """:func:`covering_candidates` of the plant's :func:`partial_fractions`.

    Parameters
    ----------
    ss : StateSpace
        The plant as given.
    co : Coordinates or None
        Its modal coordinates (needed only when A is not block diagonal).

    Returns
    -------
    (ndarray or None, str)
        The candidates and "", or None and why not (no block structure and no modal basis, or the
        covering could not be completed).
    """
    pf = partial_fractions(ss, co)
    if pf is None:
        return None, NO_STRUCTURE
    return covering_candidates(pf)
