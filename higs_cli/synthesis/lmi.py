"""K_h from the stability LMI ``K_h^-1 - G(0) > 0`` (docs/theory.md §4), solved as a convex SDP.

Every requirement has the form ``K^-1 >= M`` with ``M = M^T >= 0`` and diagonal ``K > 0``:

- stability with margin:   ``M = sym G(0) + eps I``          (``--margin EPS``)
- DC-gain increase <= X:   ``M = sym G(0) / (1 - 1/X)``       (``--max-dc-gain-increase X``)

and ``K^-1 >= L L^T  <=>  L^T K L <= I`` (for ``K > 0``), which is *linear* in K and needs no
inverse of a possibly singular ``M``. Objectives over the feasible diagonal K:

- ``max-min``   the largest common gain ``K = t I``. This ``t`` is also the largest achievable
                ``min_i k_i``: if K is feasible then so is ``(min_i k_i) I <= K``.
- ``max-trace`` maximize ``sum_i k_i``;  ``logdet``: maximize ``sum_i log k_i``.

Single HIGS: the same with a 1x1 G(0). Cascade: the loop gain in gain mode is ``k1 k2``, so the LMI
bounds ``P = k1 k2``; the split ``k1 = k2 = sqrt(P)`` is canonical because the cascade is invariant
under ``(k1, w1, k2, w2) -> (c k1, c w1, k2/c, w2/c)``, and the NNI condition becomes ``w1 <= w2``.

The solver status proves nothing: the returned gains are checked independently (eigenvalues of
``K^-1 - sym G(0)``) and, if they sit on or beyond a boundary, scaled back until they pass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from higs_cli.errors import ArgumentError, InputError, NegativeResult

OBJECTIVES = ("max-min", "max-trace", "logdet")
# Relative slack kept from every boundary after the check: the theorem needs K^-1 - G(0) > 0 strictly.
BACKOFF_SLACK = 1e-7
# Relative size below which an eigenvalue of sym G(0) counts as rounding noise (projected to 0).
PSD_TOL = 1e-9
# Relative skew part of G(0) above which we warn (an NI plant has a symmetric G(0)).
SKEW_WARN = 1e-6


@dataclass(frozen=True)
class Requirement:
    """One constraint ``K^-1 >= M`` with its name and, after the check, how close K is to it."""

    name: str
    M: np.ndarray
    load: float = math.nan   # lambda_max(K^1/2 M K^1/2): <= 1 means satisfied

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "load": self.load, "satisfied": bool(self.load <= 1.0)}


@dataclass(frozen=True)
class LmiResult:
    """The gains and their independent check.

    ``loop_gain`` is the diagonal of the K that the stability LMI sees (cascade: ``k1 k2``);
    ``k_h`` the controller gains. ``margin = lambda_min(K^-1 - sym G(0))`` is recomputed from the
    final gains; ``dc_gain_increase = 1 / (1 - lambda_max(K^1/2 sym G(0) K^1/2))``.
    """

    ctrl_type: str
    objective: str
    k_h: tuple[float, ...]
    loop_gain: tuple[float, ...]
    optimum_loop_gain: tuple[float, ...]
    gain_fraction: float
    status: str
    solver: str
    margin: float
    margin_required: float
    dc_gain_increase: float
    max_dc_gain_increase: float
    equal_gain_bound: float
    backoff: float
    skew_relative: float
    requirements: tuple[Requirement, ...]
    static_gain_closed_loop: np.ndarray   # (I - G0 K)^-1 G0: steady state in gain mode
    warnings: tuple[str, ...] = field(default=())

    def with_fraction(self, G0: np.ndarray, fraction: float) -> "LmiResult":
        """The same optimum scaled by ``fraction`` (re-checked from scratch)."""
        return _finish(G0, self.ctrl_type, self.objective, np.array(self.optimum_loop_gain), fraction,
                       self.status, self.solver, self.margin_required, self.max_dc_gain_increase,
                       self.requirements, self.warnings)

    def to_dict(self) -> dict[str, Any]:
        return {
            "objective": self.objective, "status": self.status, "solver": self.solver,
            "margin": self.margin, "margin_required": self.margin_required,
            "k_h": list(self.k_h), "loop_gain": list(self.loop_gain),
            "optimum_loop_gain": list(self.optimum_loop_gain), "gain_fraction": self.gain_fraction,
            "dc_gain_increase": self.dc_gain_increase, "max_dc_gain_increase": self.max_dc_gain_increase,
            "equal_gain_bound": self.equal_gain_bound, "backoff": self.backoff,
            "skew_relative": self.skew_relative,
            "requirements": [r.to_dict() for r in self.requirements],
            "static_gain_closed_loop": self.static_gain_closed_loop,
            "warnings": list(self.warnings),
        }


def loads(k: np.ndarray, M: np.ndarray) -> float:
    """``lambda_max(K^1/2 M K^1/2)`` for ``K = diag(k)``; ``K^-1 >= M`` iff this is <= 1."""
    r = np.sqrt(k)
    return float(np.linalg.eigvalsh(r[:, None] * M * r[None, :])[-1])


def gain_report(G0: np.ndarray, loop_gain) -> tuple[float, float]:
    """Independent check of diagonal loop gains: ``(margin, dc_gain_increase)`` with
    ``margin = lambda_min(K^-1 - sym G(0))`` and ``1 / (1 - lambda_max(K^1/2 sym G(0) K^1/2))``."""
    G0 = np.atleast_2d(np.asarray(G0, float))
    k = np.atleast_1d(np.asarray(loop_gain, float))
    G0s = 0.5 * (G0 + G0.T)
    margin = float(np.linalg.eigvalsh(np.diag(1.0 / k) - G0s)[0])
    lam = loads(k, G0s)
    return margin, (1.0 / (1.0 - lam) if lam < 1.0 else math.inf)


def _psd_part(G0s: np.ndarray, scale: float, src: str) -> np.ndarray:
    lam, V = np.linalg.eigh(G0s)
    if lam[0] < -PSD_TOL * scale:
        raise NegativeResult(
            f"{src}: G(0) is not positive semidefinite (eigenvalue {lam[0]:.6g} of its symmetric part): "
            "the plant is not NI at DC, and the LMI K_h^-1 - G(0) > 0 is convex in K_h only for "
            "G(0) >= 0; no K_h is offered (not even with force)")
    lam = np.clip(lam, 0.0, None)
    return (V * lam) @ V.T


def requirements_for(G0s: np.ndarray, margin: float, max_dc_gain_increase: float,
                     label: str = "") -> list[Requirement]:
    n = G0s.shape[0]
    tag = f" ({label})" if label else ""
    reqs = [Requirement(f"K^-1 - G(0) >= {margin:g} I{tag}", G0s + margin * np.eye(n))]
    if math.isfinite(max_dc_gain_increase):
        alpha = 1.0 / (1.0 - 1.0 / max_dc_gain_increase)
        reqs.append(Requirement(f"DC-gain increase <= {max_dc_gain_increase:g}{tag}", alpha * G0s))
    return reqs


def solve_gains(G0: np.ndarray, *, ctrl_type: str, objective: str = "max-min", margin: float = 0.0,
                max_dc_gain_increase: float = 3.0, gain_fraction: float = 1.0,
                min_gain: float | None = None, nearby_G0: np.ndarray | None = None,
                source: str = "plant") -> LmiResult:
    """Largest gains (by ``objective``) with every requirement met, then checked independently.

    Parameters
    ----------
    G0 : (p, p) array
        DC gain of the plant; only its symmetric part enters (a warning reports the skew part).
    ctrl_type : {"higs", "multi_higs", "cascade_higs"}
    margin : float
        ``eps`` in ``K^-1 - sym G(0) >= eps I``.
    max_dc_gain_increase : float
        ``X > 1`` (``inf`` disables).
    gain_fraction : float
        Fraction in (0, 1] of the optimal gains actually used.
    min_gain : float, optional
        Lower bound on every loop gain; with it a margin can be infeasible.
    nearby_G0 : array, optional
        DC gain of the nearby NI plant (``ni_within_precision``): its requirements are added.

    Raises
    ------
    NegativeResult
        G(0) not PSD, a channel the LMI does not bound, or an infeasible request.
    """
    G0 = np.atleast_2d(np.asarray(G0, dtype=float))
    if objective not in OBJECTIVES:
        raise ArgumentError("objective", f"expected one of {', '.join(OBJECTIVES)}, got {objective!r}")
    if not np.all(np.isfinite(G0)):
        raise NegativeResult(f"{source}: G(0) is not finite (a pole at s = 0?): the DC-gain LMI needs det A != 0")
    p = G0.shape[0]
    if ctrl_type in ("higs", "cascade_higs") and G0.shape != (1, 1):
        raise InputError(source, "shape", f"{ctrl_type} is for SISO plants; this plant is {p}x{G0.shape[1]} (use multi_higs)")
    scale = max(float(np.linalg.norm(G0, 2)), np.finfo(float).tiny)
    skew = float(np.linalg.norm(0.5 * (G0 - G0.T), 2)) / scale
    warnings = []
    if skew > SKEW_WARN:
        warnings.append(f"G(0) is not symmetric (skew part {skew:.2g} of ||G(0)||); only its symmetric "
                        "part enters x^T (K^-1 - G(0)) x, and an NI plant has a symmetric G(0)")
    G0s = _psd_part(0.5 * (G0 + G0.T), scale, source)
    reqs = requirements_for(G0s, margin, max_dc_gain_increase)
    if nearby_G0 is not None:
        Gn = np.atleast_2d(np.asarray(nearby_G0, float))
        Gns = _psd_part(0.5 * (Gn + Gn.T), scale, f"{source} (nearby NI plant)")
        reqs += requirements_for(Gns, margin, max_dc_gain_increase, "nearby NI plant")
    d = np.max([np.diag(r.M) for r in reqs], axis=0)
    if np.any(d <= PSD_TOL * scale):
        i = int(np.argmin(d))
        raise NegativeResult(f"{source}: channel {i + 1} has zero DC gain, so the LMI does not bound its "
                             "gain; ask for a margin EPS > 0 (then k_h <= 1/EPS)")
    if min_gain is not None:
        _check_min_gain(reqs, min_gain, margin, G0s, source)
    k_opt, status, solver = _solve(reqs, d, objective, min_gain)
    return _finish(G0, ctrl_type, objective, k_opt, gain_fraction, status, solver, margin,
                   max_dc_gain_increase, tuple(reqs), tuple(warnings))


def _check_min_gain(reqs: list[Requirement], kmin: float, margin: float, G0s: np.ndarray, src: str) -> None:
    """With ``K >= kmin I``, ``K^-1 <= I/kmin``: the request is feasible iff ``K = kmin I`` meets it."""
    k = np.full(G0s.shape[0], kmin)
    worst = max(reqs, key=lambda r: loads(k, r.M))
    if loads(k, worst.M) > 1.0 + 1e-12:
        best_margin = 1.0 / kmin - float(np.linalg.eigvalsh(G0s)[-1])
        raise NegativeResult(
            f"{src}: infeasible: no diagonal K_h >= {kmin:g} I meets '{worst.name}'; the largest margin "
            f"achievable with k_i >= {kmin:g} is lambda_min(I/{kmin:g} - G(0)) = {best_margin:.6g}"
            f" (asked {margin:g})")


def _solve(reqs: list[Requirement], d: np.ndarray, objective: str,
           min_gain: float | None) -> tuple[np.ndarray, str, str]:
    """Solve in Jacobi-scaled variables ``kappa_i = k_i d_i`` (O(1) whatever the plant's units)."""
    import cvxpy as cp

    c = d.size
    S = 1.0 / np.sqrt(d)
    Ls = []
    for r in reqs:
        lam, V = np.linalg.eigh(r.M)
        L = V * np.sqrt(np.clip(lam, 0.0, None))
        Ls.append(S[:, None] * L)   # K^-1 >= L L^T  <=>  (S^-1 ... ) scaled: Ln^T diag(kappa) Ln <= I
    if objective == "max-min":
        base = 1.0 / np.max(d)          # K = tau * base * I
        tau = cp.Variable(nonneg=True)
        kappa = tau * base * d
        goal = cp.Maximize(tau)
    else:
        kappa = cp.Variable(c, nonneg=True)
        goal = cp.Maximize(cp.sum(cp.multiply(kappa, np.min(d) / d))) if objective == "max-trace" \
            else cp.Maximize(cp.sum(cp.log(kappa)))
    cons = [kappa <= 1.0]   # implied (k_i M_ii <= 1); keeps the problem bounded for the solver
    for Ln in Ls:
        X = Ln.T @ cp.diag(kappa) @ Ln
        cons.append(np.eye(Ln.shape[1]) - 0.5 * (X + X.T) >> 0)
    if min_gain is not None:
        cons.append(kappa >= min_gain * d)
    prob = cp.Problem(goal, cons)
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as exc:
        raise NegativeResult(f"the K_h LMI solver failed ({exc}); no gains offered") from None
    status = str(prob.status)
    val = kappa.value
    if val is None or status not in ("optimal", "optimal_inaccurate"):
        raise NegativeResult(f"the K_h LMI is {status} (Clarabel); no gains offered")
    k = np.atleast_1d(np.asarray(val, float)).reshape(-1) / d
    if k.size == 1 and c > 1:
        k = np.full(c, k[0])
    if np.any(k <= 1e-9 * np.max(k)):
        raise NegativeResult(f"the {objective} optimum switches channel {int(np.argmin(k)) + 1} off "
                             "(k_h = 0); use objective logdet or max-min for a controller on every channel")
    return _polish(k, reqs, objective), status, "CLARABEL"


def _polish(k: np.ndarray, reqs: list[Requirement], objective: str) -> np.ndarray:
    """Push the solver's point onto the boundary the objective wants (solver tolerances are
    relative to the objective value, so a weakly weighted channel can be left short).

    max-min: one common scaling; max-trace/logdet: each gain raised in turn as far as the
    requirements allow (both objectives increase in every k_i). Feasibility only ever improves
    or stays; the final check and back-off happen afterwards.
    """
    def worst(v: np.ndarray) -> float:
        return max(loads(v, r.M) for r in reqs)

    if objective == "max-min":
        return k / worst(k)
    k = k / max(worst(k), 1.0)   # start feasible
    for i in range(k.size):
        hi_cap = 1.0 / max(float(r.M[i, i]) for r in reqs)   # diagonal bound k_i M_ii <= 1
        lo, hi = k[i], max(hi_cap, k[i])
        for _ in range(60):
            if hi - lo <= 1e-13 * hi:
                break
            mid = 0.5 * (lo + hi)
            trial = k.copy()
            trial[i] = mid
            if worst(trial) <= 1.0:
                lo = mid
            else:
                hi = mid
        k[i] = lo
    return k


def _finish(G0: np.ndarray, ctrl_type: str, objective: str, k_opt: np.ndarray, fraction: float,
            status: str, solver: str, margin: float, max_dc: float, reqs: tuple[Requirement, ...],
            warnings: tuple[str, ...]) -> LmiResult:
    """Scale, check every requirement from the final gains, back off a boundary, report."""
    if not 0.0 < fraction <= 1.0:
        raise ArgumentError("gain_fraction", f"expected a number in (0, 1], got {fraction:g}")
    k = np.asarray(k_opt, float) * fraction
    worst = max(loads(k, r.M) for r in reqs)
    backoff = 1.0
    if worst > 1.0 - BACKOFF_SLACK:      # on (or numerically past) a boundary: move strictly inside
        backoff = (1.0 - BACKOFF_SLACK) / worst
        k = k * backoff
    checked = tuple(Requirement(r.name, r.M, loads(k, r.M)) for r in reqs)
    G0s = 0.5 * (G0 + G0.T)
    m_check, dc_inc = gain_report(G0, k)   # eigenvalues of K^-1 - G0s: independent of the loads
    failed = [r.name for r in checked if not r.load <= 1.0] + \
        (["K^-1 - G(0) > 0"] if not m_check > 0.0 else [])
    if m_check < margin * (1.0 - 1e-6):
        failed.append(f"margin {m_check:.6g} < {margin:g}")
    if failed:   # cannot happen after the back-off unless the data are degenerate: say so, never hide it
        raise NegativeResult(f"the K_h LMI solution fails its independent check ({'; '.join(failed)})")
    equal_bound = 1.0 / float(np.linalg.eigvalsh(G0s)[-1]) if np.any(G0s) else math.inf
    static = np.linalg.solve(np.eye(G0.shape[0]) - G0 * k[None, :], G0)
    k_h = (math.sqrt(k[0]), math.sqrt(k[0])) if ctrl_type == "cascade_higs" else tuple(float(v) for v in k)
    return LmiResult(ctrl_type=ctrl_type, objective=objective, k_h=k_h, loop_gain=tuple(float(v) for v in k),
                     optimum_loop_gain=tuple(float(v) for v in k_opt), gain_fraction=float(fraction),
                     status=status, solver=solver, margin=m_check, margin_required=float(margin),
                     dc_gain_increase=float(dc_inc), max_dc_gain_increase=float(max_dc),
                     equal_gain_bound=equal_bound, backoff=float(backoff),
                     skew_relative=float(np.linalg.norm(0.5 * (G0 - G0.T), 2) / max(np.linalg.norm(G0, 2), 1e-300)),
                     requirements=checked, static_gain_closed_loop=static, warnings=warnings)
