"""The block-diagonal structure of a state matrix, from its sparsity pattern alone."""

from __future__ import annotations

import numpy as np


def diagonal_blocks(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The diagonal blocks of A: the connected components of its graph.

    States i and j are in one block when A[i, j] or A[j, i] is nonzero (directly or through other
    states); after the permutation that sorts the labels, A is block diagonal with those blocks,
    exactly (no tolerance: the entries that are exactly zero are the structure). A modal
    realization gives one block per pole or pole pair, a dense A one block.

    Parameters
    ----------
    A : ndarray
        A square matrix.

    Returns
    -------
    (int, ndarray)
        The number of blocks and the block label (0, 1, ...) of each state.

    Examples
    --------
    >>> import numpy as np
    >>> from higs_cli.lti.structure import diagonal_blocks
    >>> A = np.array([[1.0, 0, 2], [0, 3, 0], [4, 0, 5]])
    >>> n, label = diagonal_blocks(A)
    >>> int(n), label.tolist()
    (2, [0, 1, 0])
    """
    A = np.asarray(A)
    n = A.shape[0]
    if n == 0:
        return np.int64(0), np.zeros(0, np.int64)
    nz = A != 0
    if np.count_nonzero(nz) > n * n - 2 * (n - 1):
        return np.int64(1), np.zeros(n, np.int64)  # too few zeros to split even one state off
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    # a sparse graph: the dense-input path of connected_components goes through masked arrays (slow)
    ncomp, label = connected_components(csr_matrix(nz | nz.T), directed=False)
    return np.int64(ncomp), label.astype(np.int64)


def block_indices(label: np.ndarray) -> list[np.ndarray]:
    """The state indices of each block (ascending within a block), from :func:`diagonal_blocks`'s labels."""
    order = np.argsort(label, kind="stable")
    cuts = np.flatnonzero(np.diff(label[order])) + 1
    return np.split(order, cuts)


def _stacked_blocks(M: np.ndarray):
    """The diagonal blocks of a square M that is block diagonal, stacked by size, or None."""
    M = np.asarray(M)
    if M.ndim != 2 or M.shape[0] != M.shape[1] or M.shape[0] < 2:
        return None
    ncomp, label = diagonal_blocks(M)
    if ncomp <= 1:
        return None
    out = {}
    for idx in block_indices(label):
        out.setdefault(idx.size, []).append(idx)
    return [M[np.stack(g)[:, :, None], np.stack(g)[:, None, :]] for g in out.values()]


def singular_values(M: np.ndarray) -> np.ndarray:
    """All singular values of M (unordered): block by block when M is block diagonal (the singular values
    of a block-diagonal matrix are its blocks'), in O(sum of block sizes cubed) instead of O(n^3)."""
    blocks = _stacked_blocks(M)
    if blocks is None:
        return np.linalg.svd(np.asarray(M), compute_uv=False)
    return np.concatenate([np.linalg.svd(b, compute_uv=False).ravel() for b in blocks])


def norm2(M: np.ndarray) -> float:
    """The spectral norm ||M||_2 (0 for an empty M), block by block when M is block diagonal."""
    M = np.asarray(M)
    if M.size == 0:
        return 0.0
    return float(np.max(singular_values(M)))


def cond2(M: np.ndarray) -> float:
    """The 2-norm condition number sigma_max / sigma_min (inf when singular), block by block when M is
    block diagonal."""
    s = singular_values(M)
    lo = float(np.min(s))
    return float(np.max(s)) / lo if lo > 0 else np.inf


def solve(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(A, B)``, block by block when A is block diagonal.

    LU with partial pivoting never pivots across the blocks of a block-diagonal A (the other rows of
    a column are exactly zero) and its updates there add exact zeros, so the blockwise solve gives the
    dense solve's numbers at O(sum of block sizes cubed) work. Raises ``LinAlgError`` when A is
    singular (some block is).
    """
    A, B = np.asarray(A), np.asarray(B)
    if A.ndim != 2 or A.shape[0] < 2 or B.ndim != 2:
        return np.linalg.solve(A, B)
    ncomp, label = diagonal_blocks(A)
    if ncomp <= 1:
        return np.linalg.solve(A, B)
    X = np.empty(B.shape, np.result_type(A, B))
    groups: dict[int, list[np.ndarray]] = {}
    for idx in block_indices(label):
        groups.setdefault(idx.size, []).append(idx)
    for g in groups.values():
        I = np.stack(g)  # noqa: E741 - (K, size) state indices
        X[I] = np.linalg.solve(A[I[:, :, None], I[:, None, :]], B[I])
    return X
