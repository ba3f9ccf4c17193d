"""The block-diagonal structure of a state matrix, from its sparsity pattern alone."""

from __future__ import annotations

import numpy as np


def diagonal_blocks(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(number of blocks, block label per state): the connected components of the graph of A.

    States i and j are in one block when A[i, j] or A[j, i] is nonzero (directly or through other
    states); after the permutation that sorts the labels, A is block diagonal with those blocks,
    exactly (no tolerance: the entries that are exactly zero are the structure). A modal
    realization gives one block per pole or pole pair, a dense A one block.
    """
    from scipy.sparse.csgraph import connected_components

    A = np.asarray(A)
    if A.shape[0] == 0:
        return np.int64(0), np.zeros(0, np.int64)
    ncomp, label = connected_components((A != 0) | (A.T != 0), directed=False)
    return np.int64(ncomp), label.astype(np.int64)


def block_indices(label: np.ndarray) -> list[np.ndarray]:
    """The state indices of each block (ascending within a block), from :func:`diagonal_blocks`'s labels."""
    order = np.argsort(label, kind="stable")
    cuts = np.flatnonzero(np.diff(label[order])) + 1
    return np.split(order, cuts)
