"""An explicit NI-lemma certificate for plants whose modes are decoupled (no SDP).

In the real modal coordinates of :func:`higs_cli.ni.scaling.modal_coordinates` a modal plant has a
block-diagonal A (one 2x2 block per oscillatory mode, 1x1 per real pole). Then a block-diagonal
Yh = diag(Y_k) solves the NI lemma when every mode's own small problem is solved:
B_k + A_k Y_k C_k^T = 0, Y_k > 0, A_k Y_k + Y_k A_k^T <= 0. Each is 3 unknowns at most: the
equality fixes Y_k up to (at most) one free parameter t, and the 2x2 Lyapunov block
[[a, b], [b, c]](t) (affine in t) is <= 0 iff a <= 0, c <= 0 and a c - b^2 >= 0; t is chosen at the
maximum of that quadratic. (For a collocated mechanical mode this gives Y = diag(1/w^2, 1), with a
singular Lyapunov block, so the choice must be exact, not a numerical minimum.)

The construction is O(n) small problems plus an O(n^3) back-transformation; the candidate is
then checked by :func:`higs_cli.ni.lmi.xiong_from_Y` in the original coordinates, with the same
acceptance rule as an SDP solution. Nothing here is trusted without that check.
"""

from __future__ import annotations

import time

import numpy as np

from higs_cli.ni.result import Certificate
from higs_cli.ni.scaling import Coordinates
from higs_cli.plant import StateSpace

_EPS = np.finfo(float).eps
# the equality of one mode must be solvable to this relative level, else the mode is not of the
# decoupled NI form and no explicit certificate is attempted
_EQ_REL = 1e-9


def _sym_basis(b: int) -> list[np.ndarray]:
    if b == 1:
        return [np.ones((1, 1))]
    return [np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0.0, 1.0], [1.0, 0.0]]), np.array([[0.0, 0.0], [0.0, 1.0]])]


def _lyap(Ak: np.ndarray, Y: np.ndarray) -> np.ndarray:
    return Ak @ Y + Y @ Ak.T


def _pick_t(Ak: np.ndarray, Y0: np.ndarray, N: np.ndarray) -> float:
    """The free parameter that makes L(t) = L(Y0 + t N) NSD, exactly where that is a single point."""
    L0, L1 = _lyap(Ak, Y0), _lyap(Ak, N)
    if L0.shape == (1, 1):
        return 0.0
    a0, b0, c0 = L0[0, 0], L0[0, 1], L0[1, 1]
    a1, b1, c1 = L1[0, 0], L1[0, 1], L1[1, 1]
    # q(t) = a c - b^2 = q2 t^2 + q1 t + q0
    q2 = a1 * c1 - b1 * b1
    q1 = a0 * c1 + a1 * c0 - 2 * b0 * b1
    if q2 < 0:
        return float(-q1 / (2 * q2))
    from scipy.optimize import minimize_scalar  # q not concave: fall back to the convex lambda_max

    res = minimize_scalar(lambda t: np.linalg.eigvalsh(L0 + t * L1)[-1])
    return float(res.x)


def _mode_Y(Ak: np.ndarray, Bk: np.ndarray, Ck: np.ndarray) -> np.ndarray | None:
    """Y_k for one decoupled mode, or None when its equality has no solution or too much freedom."""
    basis = _sym_basis(Ak.shape[0])
    M = np.column_stack([np.ravel(Ak @ E @ Ck.T) for E in basis])
    rhs = -np.ravel(Bk)
    U, sv, Vt = np.linalg.svd(M, full_matrices=True)
    r = int(np.sum(sv > 1e3 * _EPS * max(sv[0], 1e-300))) if sv.size else 0
    if r == 0:
        return None
    y0 = Vt[:r].T @ ((U[:, :r].T @ rhs) / sv[:r])
    if np.linalg.norm(M @ y0 - rhs) > _EQ_REL * max(np.linalg.norm(rhs), 1e-300):
        return None
    Y0 = sum(c * E for c, E in zip(y0, basis))
    null = Vt[r:]
    if null.shape[0] == 0:
        return Y0
    if null.shape[0] > 1:
        return None
    N = sum(c * E for c, E in zip(null[0], basis))
    return Y0 + _pick_t(Ak, Y0, N) * N


def modal_certificate(ss: StateSpace, co: Coordinates) -> tuple[Certificate | None, str]:
    """Explicit block-diagonal NI-lemma certificate (Xiong form), checked in the original coordinates.

    Parameters
    ----------
    ss : StateSpace
        A minimal plant with det A != 0.
    co : Coordinates
        Its modal coordinates (``co.kind == "modal"``).

    Returns
    -------
    (Certificate or None, str)
        The checked certificate (``verified`` says whether it passes the acceptance rule of
        :mod:`higs_cli.ni.lmi`), or None with the reason no candidate could be built.
    """
    from higs_cli.ni.lmi import xiong_from_Y

    t0 = time.perf_counter()
    if co.kind != "modal" or ss.n_states == 0:
        return None, "no well-conditioned modal basis"
    Am, Bm, Cm = co.transform(ss.A, ss.B, ss.C)
    n = ss.n_states
    mask = np.zeros((n, n), bool)
    for blk in co.blocks:
        idx = np.asarray(blk)
        mask[np.ix_(idx, idx)] = True
    off = np.linalg.norm(np.where(mask, 0.0, Am))
    if off > 1e3 * n * _EPS * np.linalg.norm(Am):
        return None, f"modes coupled in modal coordinates (off-block part {off / np.linalg.norm(Am):.2g} of ||A||)"
    Yh = np.zeros((n, n))
    for blk in co.blocks:
        idx = np.asarray(blk)
        Yk = _mode_Y(Am[np.ix_(idx, idx)], Bm[idx], Cm[:, idx])
        if Yk is None:
            return None, f"mode at |lambda| = {co.magnitudes[idx[0]]:.6g} has no per-mode certificate"
        Yh[np.ix_(idx, idx)] = Yk
    cert = xiong_from_Y(ss, co.T @ Yh @ co.T.T, Yh, "explicit block-diagonal construction in modal coordinates (no SDP)",
                        co.kind, time.perf_counter() - t0)
    return cert, "" if cert.verified else "explicit candidate failed the independent check"
