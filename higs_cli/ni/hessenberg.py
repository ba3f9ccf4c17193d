"""Solves with s I - H for many shifts s, H upper Hessenberg: O(n^2) per shift instead of O(n^3).

Gaussian elimination with partial pivoting on a Hessenberg matrix only ever compares and combines
two adjacent rows (everything below the subdiagonal is zero), so it is the same elimination a dense
LU does on that matrix (pivot by |Re| + |Im| as LAPACK does), without the work on zeros and without
an n x n matrix per shift; entries that are exactly zero in H (a block-diagonal modal A) are
skipped, so such a plant costs O(n m) per shift. The data stay in the given (real, orthogonally reduced) coordinates:
no complex rotation mixes the real and imaginary parts of the result, which is what keeps
j(G - G*) accurate far below eps ||G|| when it is a small difference of modal terms.

numba is imported on first use (``higs --help`` must not import it); without numba, dense LU solves.
"""

from __future__ import annotations

import numpy as np

_KERNEL = None


def _kernel():
    global _KERNEL
    if _KERNEL is None:
        from numba import njit

        @njit(cache=True, nogil=True, fastmath=False)
        def solve_many(H, ends_h, s, R, out):  # pragma: no cover - compiled
            nr, n, q = R.shape  # one right-hand side for every shift (nr = 1) or one per shift
            W = np.empty((n, n), np.complex128)
            Y = np.empty((n, q), np.complex128)
            ends = np.empty(n, np.int64)
            acc = np.empty(q, np.complex128)
            for k in range(s.size):
                kr = k if nr > 1 else 0
                # row i of s I - H is nonzero in columns i - 1 .. ends[i] only
                for i in range(n):
                    for c in range(max(i - 1, 0), ends_h[i] + 1):
                        W[i, c] = -H[i, c]
                    W[i, i] += s[k]
                    ends[i] = ends_h[i]
                    for c in range(q):
                        Y[i, c] = R[kr, i, c]
                for j in range(n - 1):
                    if W[j + 1, j] == 0:
                        continue  # nothing to eliminate (a dense LU multiplies by l = 0 here)
                    e = max(ends[j], ends[j + 1])
                    for c in range(ends[j] + 1, e + 1):
                        W[j, c] = 0
                    for c in range(ends[j + 1] + 1, e + 1):
                        W[j + 1, c] = 0
                    ends[j] = e
                    ends[j + 1] = e
                    a, b = W[j, j], W[j + 1, j]
                    if abs(b.real) + abs(b.imag) > abs(a.real) + abs(a.imag):
                        for c in range(j, e + 1):
                            t = W[j, c]
                            W[j, c] = W[j + 1, c]
                            W[j + 1, c] = t
                        for c in range(q):
                            t = Y[j, c]
                            Y[j, c] = Y[j + 1, c]
                            Y[j + 1, c] = t
                    lf = W[j + 1, j] / W[j, j]
                    for c in range(j + 1, e + 1):
                        W[j + 1, c] -= lf * W[j, c]
                    for c in range(q):
                        Y[j + 1, c] -= lf * Y[j, c]
                singular = False
                for i in range(n):
                    if W[i, i] == 0:
                        singular = True
                if singular:
                    for i in range(n):
                        for c in range(q):
                            out[k, i, c] = np.nan
                    continue
                X = out[k]
                for i in range(n - 1, -1, -1):  # rows of W and X are contiguous
                    for c in range(q):
                        acc[c] = Y[i, c]
                    for t in range(i + 1, ends[i] + 1):
                        w = W[i, t]
                        for c in range(q):
                            acc[c] -= w * X[t, c]
                    for c in range(q):
                        X[i, c] = acc[c] / W[i, i]

        _KERNEL = solve_many
    return _KERNEL


def hessenberg_solve(H: np.ndarray, s: np.ndarray, R: np.ndarray) -> np.ndarray:
    """X_k = (s_k I - H)^-1 R_k for every shift s_k (H real upper Hessenberg): (nf, n, q), NaN where
    s_k I - H is exactly singular. ``R`` is (n, q), the same for every shift, or (nf, n, q), one per
    shift (the residuals of an iterative refinement)."""
    H = np.ascontiguousarray(H, float)
    s = np.ascontiguousarray(np.atleast_1d(s), complex)
    R = np.asarray(R, complex)
    R3 = np.ascontiguousarray(R[None] if R.ndim == 2 else R)
    out = np.empty((s.size,) + R3.shape[1:], complex)
    if R3.shape[1] == 0 or s.size == 0:
        return out
    try:
        kern = _kernel()
    except ImportError:  # pragma: no cover - numba is a dependency; dense LU gives the same numbers
        for k, sk in enumerate(s):
            try:
                out[k] = np.linalg.solve(sk * np.eye(H.shape[0]) - H, R3[k if R3.shape[0] > 1 else 0])
            except np.linalg.LinAlgError:
                out[k] = np.nan
        return out
    n = H.shape[0]
    nz = H != 0
    # last structurally nonzero column per row (at least the diagonal): a block-diagonal H costs O(n)
    ends = np.maximum(np.arange(n), np.where(nz.any(axis=1), n - 1 - np.argmax(nz[:, ::-1], axis=1), 0))
    kern(H, ends.astype(np.int64), s, R3, out)
    return out
