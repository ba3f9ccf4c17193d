"""Storage functions of the paper, evaluated along simulated trajectories.

- Closed loop (Theorem "Multi-HIGS stability", single HIGS as N = 1):
  ``W = 1/2 x^T Y^-1 x + 1/2 x_h^T K_h^-1 x_h - x_h^T C x``.
- Cascade (Theorem "cascade stability"):
  ``W = 1/2 x^T Y^-1 x + a x1^2 + (k2 - 2 a k1)/(2 k1 k2^2) x2^2 - C x x2`` with
  ``0 < a < k2/(2 k1)`` and ``(k2 - 2 a k1)/(k1 k2^2) > G(0) = C Y C^T`` (W positive definite).
``Y`` is an NI-lemma certificate of the plant (``A Y + Y A^T <= 0``, ``B + A Y C^T = 0``); W is
non-increasing along closed-loop trajectories with no external input (``initial`` runs).
"""

from __future__ import annotations

import numpy as np

from higs_cli.controller import Controller
from higs_cli.errors import NegativeResult
from higs_cli.plant import StateSpace


def cascade_a(k1: float, k2: float, G0: float | None = None) -> float:
    """A valid ``a`` of the cascade storage: half of the largest admissible value.

    Without ``G0`` (the element alone) the range is ``0 < a < k2/(2 k1)``; with ``G0`` (closed loop)
    also ``a < (k2 - G0 k1 k2^2)/(2 k1)``, which needs ``k1 k2 G0 < 1``.
    """
    amax = k2 / (2 * k1)
    if G0 is not None:
        amax = min(amax, (k2 - G0 * k1 * k2 ** 2) / (2 * k1))
        if amax <= 0:
            raise NegativeResult(f"no positive definite cascade storage W: k1*k2*G(0) = {k1 * k2 * G0:.6g} >= 1")
    return 0.5 * amax


def closed_loop_storage(ss: StateSpace, controller: Controller, Y: np.ndarray, x: np.ndarray,
                        x_h: np.ndarray, *, a: float | None = None) -> np.ndarray:
    """The paper's closed-loop storage W at each sample.

    Parameters
    ----------
    ss : StateSpace
        The plant (original coordinates of ``Y``).
    controller : Controller
        ``higs``/``multi_higs`` (x_h one column per channel) or ``cascade_higs`` (columns x1, x2).
    Y : ndarray (n, n)
        NI-lemma certificate.
    x, x_h : ndarray
        Plant and HIGS states, (N, n) and (N, n_h) (or single vectors).
    a : float, optional
        Cascade parameter; default :func:`cascade_a` with ``G0 = C Y C^T``.

    Returns
    -------
    ndarray (N,)
    """
    x = np.atleast_2d(np.asarray(x, float))
    xh = np.atleast_2d(np.asarray(x_h, float))
    Y = 0.5 * (np.asarray(Y, float) + np.asarray(Y, float).T)
    L = np.linalg.cholesky(Y)
    z = np.linalg.solve(L, x.T)             # x^T Y^-1 x = |L^-1 x|^2
    quad = 0.5 * np.sum(z * z, axis=0)
    y = x @ ss.C.T
    k = np.asarray(controller.k_h, float)
    if controller.type == "cascade_higs":
        k1, k2 = k
        if a is None:
            a = cascade_a(k1, k2, float((ss.C @ Y @ ss.C.T)[0, 0]))
        x1, x2 = xh[:, 0], xh[:, 1]
        return quad + a * x1 ** 2 + (k2 - 2 * a * k1) / (2 * k1 * k2 ** 2) * x2 ** 2 - y[:, 0] * x2
    return quad + 0.5 * np.sum(xh * xh / k[None, :], axis=1) - np.sum(xh * y, axis=1)


def higs_dissipation(t: np.ndarray, e: np.ndarray, x_h: np.ndarray, controller: Controller, *,
                     a: float | None = None) -> np.ndarray:
    """``V(t_{i+1}) - V(t_i) - int e du`` over each output interval (NNI: should be <= 0).

    Per element for ``higs``/``multi_higs`` (``V = x_h^2/(2 k_h)``, supply ``e du`` with
    ``u = x_h``), one column for the cascade (``V = a x1^2 + (k2 - 2 a k1)/(2 k1 k2^2) x2^2``,
    supply ``e1 dx2``, default ``a = k2/(4 k1)``). The supply is integrated by the trapezoid rule
    on the samples, which is exact in gain mode (``u = k e``) and keeps the sign of the true slack
    in integrator mode (``dx_h`` has the sign of ``e``); only intervals containing a mode switch
    carry an O(dt^2) quadrature error. Returns (N-1, n_el), absolute units.
    """
    e = np.atleast_2d(np.asarray(e, float))
    xh = np.atleast_2d(np.asarray(x_h, float))
    k = np.asarray(controller.k_h, float)
    if controller.type == "cascade_higs":
        k1, k2 = k
        if a is None:
            a = cascade_a(k1, k2)
        V = a * xh[:, 0] ** 2 + (k2 - 2 * a * k1) / (2 * k1 * k2 ** 2) * xh[:, 1] ** 2
        supply = 0.5 * (e[1:, 0] + e[:-1, 0]) * np.diff(xh[:, 1])
        return (np.diff(V) - supply)[:, None]
    V = xh ** 2 / (2 * k[None, :])
    supply = 0.5 * (e[1:] + e[:-1]) * np.diff(xh, axis=0)
    return np.diff(V, axis=0) - supply


def dissipation_max_violation(t: np.ndarray, e: np.ndarray, x_h: np.ndarray, controller: Controller) -> float:
    """Largest positive ``dV - e du`` over the run, relative to the largest storage reached."""
    d = higs_dissipation(t, e, x_h, controller)
    k = np.asarray(controller.k_h, float)
    xh = np.atleast_2d(np.asarray(x_h, float))
    scale = float(np.max(xh ** 2 / (2 * k[None, :xh.shape[1]]) if controller.type != "cascade_higs"
                         else xh ** 2, initial=0.0)) + 1e-300
    return float(max(0.0, np.max(d, initial=0.0)) / scale)


def storage_max_increase(ss: StateSpace, controller: Controller, Y: np.ndarray, x: np.ndarray,
                         x_h: np.ndarray) -> float:
    """Largest sample-to-sample increase of W, relative to W at the first sample (theorem: <= 0).

    Meaningful for runs without external input (``initial``); round-off gives ~1e-13.
    """
    W = closed_loop_storage(ss, controller, Y, x, x_h)
    if W.size < 2:
        return 0.0
    return float(max(0.0, np.max(np.diff(W))) / (abs(W[0]) + 1e-300))
