"""Small, numerically careful LTI helpers shared by certify, design, simulate and freq."""

from __future__ import annotations

import numpy as np

from higs_cli.lti.systems import StateSpace


def freqresp(ss: StateSpace, omega: np.ndarray, *, chunk: int = 512) -> np.ndarray:
    """``G(j omega)`` for each omega, shape (nf, p, m).

    Uses the Hessenberg form of A (orthogonal, so backward stable) and an LU solve per
    frequency: no explicit inverse, safe next to lightly damped poles.
    """
    from scipy.linalg import hessenberg

    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    H, Q = hessenberg(ss.A, calc_q=True)
    Bq = Q.T @ ss.B
    Cq = ss.C @ Q
    n = ss.n_states
    out = np.empty((omega.size, ss.n_outputs, ss.n_inputs), dtype=complex)
    eye = np.eye(n)
    for s in range(0, omega.size, chunk):
        w = omega[s:s + chunk]
        M = 1j * w[:, None, None] * eye[None] - H[None]
        X = np.linalg.solve(M, np.broadcast_to(Bq, (w.size,) + Bq.shape))
        out[s:s + chunk] = Cq[None] @ X + ss.D[None]
    return out


def dc_gain(ss: StateSpace) -> np.ndarray:
    """``G(0) = D - C A^-1 B`` (requires det A != 0)."""
    return ss.D - ss.C @ np.linalg.solve(ss.A, ss.B)


def sym(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + M.T)


def zoh(ss: StateSpace, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization: ``(Ad, Bd)`` with ``x[k+1] = Ad x[k] + Bd u[k]``."""
    from scipy.linalg import expm

    n, m = ss.n_states, ss.n_inputs
    M = np.zeros((n + m, n + m))
    M[:n, :n] = ss.A * dt
    M[:n, n:] = ss.B * dt
    E = expm(M)
    return E[:n, :n].copy(), E[:n, n:].copy()
