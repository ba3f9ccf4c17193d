"""A small LMI solver on Clarabel: maximize t subject to F0 + sum_j v_j F_j >= t I, box bounds on v.

Every certificate in :mod:`higs_cli.loop` is an instance of this one problem (the multiplier search on a
frequency grid, the continuous and the sampled Lyapunov LMIs). Clarabel is called directly rather
than through cvxpy: the problems are tiny and the bisection over the gain scale solves many of them,
where cvxpy's compilation would dominate. The solver's status is returned but never trusted: callers
recompute every eigenvalue from the returned variables.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

_SQRT2 = np.sqrt(2.0)


@functools.lru_cache(maxsize=64)
def _tri(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    iu = np.triu_indices(n)
    order = np.lexsort((iu[0], iu[1]))  # column-major order of the upper triangle
    r, c = iu[0][order], iu[1][order]
    return r, c, np.where(r == c, 1.0, _SQRT2)


def svec(M: np.ndarray) -> np.ndarray:
    """Upper triangle of a symmetric matrix (or of each matrix of a stack) stacked by columns,
    off-diagonals times sqrt 2 (Clarabel's PSDTriangleCone layout)."""
    r, c, w = _tri(M.shape[-1])
    return np.real(M[..., r, c]) * w


def _embed(H: np.ndarray) -> np.ndarray:
    """Real symmetric 2k x 2k form of Hermitian k x k matrices (same eigenvalues, each twice)."""
    top = np.concatenate([H.real, -H.imag], axis=-1)
    bot = np.concatenate([H.imag, H.real], axis=-1)
    return np.concatenate([top, bot], axis=-2)


def _soc(M: np.ndarray) -> np.ndarray:
    return np.stack([M[..., 0, 0].real + M[..., 1, 1].real, M[..., 0, 0].real - M[..., 1, 1].real,
                     2 * M[..., 0, 1].real, 2 * M[..., 0, 1].imag], axis=-1)


def _cone_rows(F0: np.ndarray, F: np.ndarray, with_t: bool):
    """(rows of A for (v, t), b, cone kind, cone size, count) for F0 + sum v_j F_j - t I in the
    cheapest cone; F0 may be a stack (nb, k, k) with F (nb, nv, k, k) (nb cones of one kind).

    1x1: a nonnegative row; 2x2 (real or Hermitian) [[a, b], [b*, c]] >= 0: the second-order cone
    (a + c, a - c, 2 Re b, 2 Im b); larger: the PSD cone (complex ones embedded as real 2k x 2k)."""
    if F0.ndim == 2:
        F0, F = F0[None], F[None]
    nb, nv, k = F.shape[0], F.shape[1], F0.shape[-1]
    tcoef = 1.0 if with_t else 0.0
    if k == 1:
        A = np.concatenate([-F.real[:, :, 0, 0], np.full((nb, 1), tcoef)], axis=1)
        return A, F0.real[:, 0, 0], "nonneg", 1, nb
    if k == 2:
        tvec = np.array([2.0 * tcoef, 0.0, 0.0, 0.0])
        Fs = _soc(F)  # (nb, nv, 4)
        A = np.concatenate([-np.swapaxes(Fs, 1, 2), np.broadcast_to(tvec[None, :, None], (nb, 4, 1))], axis=2)
        return A.reshape(nb * 4, nv + 1), _soc(F0).reshape(-1), "soc", 4, nb
    if np.iscomplexobj(F0) or np.iscomplexobj(F):
        F0, F, k = _embed(np.asarray(F0, complex)), _embed(np.asarray(F, complex)), 2 * k
    tvec = svec(np.eye(k)) * tcoef
    Fs = svec(F)  # (nb, nv, kk)
    kk = Fs.shape[-1]
    A = np.concatenate([-np.swapaxes(Fs, 1, 2), np.broadcast_to(tvec[None, :, None], (nb, kk, 1))], axis=2)
    return A.reshape(nb * kk, nv + 1), svec(F0).reshape(-1), "psd", k, nb


@dataclass(frozen=True)
class LMIBlock:
    """F0 + sum_j v_j F[j] >= t I (``F`` has shape (nv, k, k), real symmetric or complex Hermitian);
    ``with_t=False`` drops the t I. A stack F0 (nb, k, k), F (nb, nv, k, k) is nb such blocks."""

    F0: np.ndarray
    F: np.ndarray
    with_t: bool = True


@dataclass(frozen=True)
class SDPSolution:
    v: np.ndarray
    t: float
    status: str


def maximize_margin(blocks: list[LMIBlock], lower: np.ndarray, upper: np.ndarray,
                    t_max: float = 1.0, *, cost: np.ndarray | None = None, t_min: float | None = None) -> SDPSolution:
    """Maximize t over (v, t) subject to the LMI blocks, ``lower <= v <= upper`` and ``t <= t_max``.

    With ``cost`` (and ``t_min``), minimize cost . v subject to t >= t_min instead: the second
    stage that keeps a certificate well scaled. Infinite bounds are left out. Returns the
    solver's v and t (unverified).
    """
    import clarabel
    from scipy import sparse

    nv = lower.size
    nx = nv + 1  # last variable is t
    rows_A, rows_b, cones = [], [], []
    lin_A, lin_b = [], []
    for j in range(nv):
        if np.isfinite(lower[j]):  # v_j >= lower: s = v_j - lower >= 0 -> A = -e_j, b = -lower
            a = np.zeros(nx)
            a[j] = -1.0
            lin_A.append(a)
            lin_b.append(-lower[j])
        if np.isfinite(upper[j]):
            a = np.zeros(nx)
            a[j] = 1.0
            lin_A.append(a)
            lin_b.append(upper[j])
    a = np.zeros(nx)
    a[nv] = 1.0
    lin_A.append(a)
    lin_b.append(t_max)
    if t_min is not None:  # t >= t_min: s = t - t_min >= 0 -> A = -e_t, b = -t_min
        a = np.zeros(nx)
        a[nv] = -1.0
        lin_A.append(a)
        lin_b.append(-t_min)
    rows_A.append(np.array(lin_A))
    rows_b.append(np.array(lin_b))
    cones.append(clarabel.NonnegativeConeT(len(lin_b)))
    for blk in blocks:
        a, b, kind, k, count = _cone_rows(blk.F0, blk.F, blk.with_t)
        rows_A.append(a)
        rows_b.append(b)
        if kind == "nonneg":
            cones.append(clarabel.NonnegativeConeT(count))
        else:
            make = clarabel.SecondOrderConeT if kind == "soc" else clarabel.PSDTriangleConeT
            cones += [make(k) for _ in range(count)]
    A = sparse.csc_matrix(np.vstack(rows_A))
    b = np.concatenate(rows_b)
    q = np.zeros(nx)
    if cost is None:
        q[nv] = -1.0
    else:
        q[:nv] = cost
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = 1e-9
    settings.tol_gap_rel = 1e-9
    settings.tol_feas = 1e-9
    solver = clarabel.DefaultSolver(sparse.csc_matrix((nx, nx)), q, A, b, cones, settings)
    sol = solver.solve()
    x = np.asarray(sol.x, float)
    return SDPSolution(x[:nv].copy(), float(x[nv]), str(sol.status))
