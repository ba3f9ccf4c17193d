"""Well-conditioned coordinates for the NI tests.

Lightly damped plants whose modes span decades give badly scaled matrices: in (q, dq/dt)
coordinates a 10 kHz mode has entries 1e8 next to 1. The LMI and the even pencil are solved in
*real modal coordinates* (one normal 2x2 block [[s, w], [-w, s]] per mode), with each block's state
scaled so that the NI-lemma Y is of order one (see :func:`modal_coordinates`). When the eigenvector
matrix is ill-conditioned (defective or nearly repeated poles) we fall back to diagonal balancing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_COND_MAX = 1e8  # beyond this the modal basis loses more digits than balancing does


@dataclass(frozen=True)
class Coordinates:
    """x = T z. ``blocks`` lists the state indices of each mode (1 or 2 states)."""

    T: np.ndarray
    Tinv: np.ndarray
    blocks: tuple[tuple[int, ...], ...]
    magnitudes: np.ndarray  # |lambda| per state (for row scaling), > 0
    kind: str  # "modal" or "balanced"

    def transform(self, A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.Tinv @ A @ self.T, self.Tinv @ B, C @ self.T


def _real_modal_basis(A: np.ndarray) -> tuple[np.ndarray, list[tuple[int, ...]], np.ndarray] | None:
    lam, V = np.linalg.eig(A)
    n = A.shape[0]
    scale = max(np.max(np.abs(lam)), 1e-300)
    cols, blocks, mags = [], [], []
    used = np.zeros(n, bool)
    for i in np.argsort(np.abs(lam)):
        if used[i]:
            continue
        used[i] = True
        v = V[:, i]
        if abs(lam[i].imag) <= 1e-12 * scale:
            cols.append(v.real / np.linalg.norm(v.real) if np.linalg.norm(v.real) > 0 else v.imag)
            blocks.append((len(cols) - 1,))
            mags.append(abs(lam[i]))
        else:
            # mark the conjugate partner as used
            d = np.abs(lam - np.conj(lam[i]))
            d[used] = np.inf
            used[int(np.argmin(d))] = True
            v = v * np.exp(-1j * np.angle(v[np.argmax(np.abs(v))]))  # make the basis well separated
            cols += [v.real, v.imag]
            blocks.append((len(cols) - 2, len(cols) - 1))
            mags += [abs(lam[i])] * 2
    if len(cols) != n:
        return None
    T = np.column_stack(cols)
    from higs_cli.lti.structure import cond2

    if not np.all(np.isfinite(T)) or cond2(T) > _COND_MAX:
        return None
    return T, blocks, np.asarray(mags)


def modal_coordinates(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> Coordinates:
    """Coordinates in which A is (nearly) block diagonal and the NI-lemma Y is O(1).

    For one lightly damped mode, B_k ~ -A_k Y_kk C_k^T gives Y_kk ~ ||B_k|| / (|lambda_k| ||C_k||);
    scaling the block's states by s_k = sqrt(||B_k|| / (|lambda_k| ||C_k||)) makes it ~ 1.
    """
    n = A.shape[0]
    if n == 0:  # a static gain G = D: nothing to transform
        e = np.zeros((0, 0))
        return Coordinates(e, e.copy(), (), np.zeros(0), "modal")
    from scipy.linalg import matrix_balance

    # exact diagonal balancing first (powers of 2): a badly scaled realization then has the same
    # well-conditioned modal basis as a well scaled one
    _, Db = matrix_balance(A, permute=False, separate=True)
    db = np.asarray(Db[0], float)
    base = _real_modal_basis(A * db[None, :] / db[:, None])
    if base is not None:
        base = (db[:, None] * base[0], base[1], base[2])
    if base is None:
        _, T = matrix_balance(A, permute=False)
        T = np.asarray(T, float)
        blocks = [(i,) for i in range(n)]
        mags = np.full(n, max(np.linalg.norm(A, 2), 1e-300))
        kind = "balanced"
    else:
        T, blocks, mags = base
        kind = "modal"
    Tinv = np.linalg.inv(T)
    Bm, Cm = Tinv @ B, C @ T
    s = np.ones(n)
    floor = max(np.max(mags), 1.0) * 1e-12
    for blk in blocks:
        idx = list(blk)
        nb, nc = np.linalg.norm(Bm[idx]), np.linalg.norm(Cm[:, idx])
        mag = max(mags[idx[0]], floor)
        if nb > 0 and nc > 0:
            s[idx] = np.sqrt(nb / (mag * nc))
    T = T * s[None, :]
    Tinv = Tinv / s[:, None]
    mags = np.maximum(mags, floor)
    return Coordinates(T, Tinv, tuple(tuple(b) for b in blocks), mags, kind)
