"""Invariants checked along a run: sector, HIGS dissipation, closed-loop storage W.

Sector (every sample): ``x_h`` between 0 and ``k_h e`` for each element (cascade: H2's input is x1).

HIGS dissipation, ``V = x_h^2 / (2 k_h)``, ``u = x_h``:

- sampled element (discrete engine), *step-advanced* form ``V_{k+1} - V_k <= e_{k+1} (u_{k+1} - u_k)``.
  It holds exactly for integrate-then-project: write a = u_{k+1}, b = u_k, e' = e_{k+1}; the claim is
  ``(a - b)((a + b)/2 - e') <= 0``. If a > b with e' >= 0 then b < a <= k e' (a in the sector); if
  e' < 0, b < a <= 0 forces e_k < 0 (b in the sector at k), so the integrator moved down and a > b
  can only come from the projection onto k e' > b. The case a < b is symmetric. So only round-off
  shows here; the form with e_k instead of e_{k+1} does *not* hold and is reported for comparison.
- continuous engine (output on a grid): ``dV <= e du`` integrated with the trapezoidal rule, exact
  in gain mode, O(h^2) on grid intervals containing a mode switch: reported as behaviour, with
  the number of intervals that show a violation.

Relative violations are relative to the largest storage ``max V`` reached in the run.

Closed-loop storage of the paper (multi-HIGS, given an NI certificate ``Y`` of the plant):
``W = 1/2 x^T Y^-1 x + 1/2 x_h^T K_h^-1 x_h - x_h^T C x``. Its decrease is proved for the
continuous loop without input; for the sampled loop (and with any input) there is no theorem, so
the result reports how W behaves (largest increase, relative to W at the start) and says so.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from higs_cli.controller import Controller
from higs_cli.plant import StateSpace
from higs_cli.sim.trajectory import Trajectory


def sector_check(tr: Trajectory, controller: Controller) -> dict[str, Any]:
    """Largest distance of x_h outside [min(0, k e), max(0, k e)], absolute and relative."""
    if tr.x_h.shape[1] == 0:
        return {"sector_max_violation": 0.0, "sector_relative_violation": 0.0}
    k = np.asarray(controller.k_h, float)[None, :]
    b = k * tr.e
    viol = np.maximum(np.maximum(tr.x_h - np.maximum(0.0, b), np.minimum(0.0, b) - tr.x_h), 0.0)
    scale = float(np.max(np.abs(b), initial=0.0))
    vmax = float(np.max(viol, initial=0.0))
    return {"sector_max_violation": vmax, "sector_relative_violation": vmax / scale if scale > 0 else 0.0}


def dissipation_check(tr: Trajectory, controller: Controller) -> dict[str, Any]:
    """Largest violation of the HIGS dissipation inequality (form depends on the engine)."""
    if tr.x_h.shape[1] == 0 or tr.t.size < 2:
        return {"dissipation_max_violation": 0.0, "dissipation_form": "none"}
    k = np.asarray(controller.k_h, float)[None, :]
    u = tr.x_h
    dV = np.diff(u ** 2, axis=0) / (2 * k)
    du = np.diff(u, axis=0)
    e0, e1 = tr.e[:-1], tr.e[1:]
    scale = float(np.max(u ** 2 / (2 * k), initial=0.0))   # the largest storage reached
    out: dict[str, Any] = {}
    if tr.engine == "discrete":
        main = np.max(dV - e1 * du, initial=0.0)
        other = np.max(dV - e0 * du, initial=0.0)
        out["dissipation_form"] = "step-advanced: V[k+1]-V[k] <= e[k+1] (u[k+1]-u[k]) (exact for the sampled HIGS)"
        out["dissipation_backward_form_max_violation"] = max(float(other), 0.0)
    else:
        slack = dV - 0.5 * (e0 + e1) * du
        main = np.max(slack, initial=0.0)
        out["dissipation_form"] = ("dV <= e du, trapezoidal rule on the output grid (exact in gain mode, "
                                   "O(h^2) error on intervals that contain a mode switch)")
        out["dissipation_violating_intervals"] = int(np.count_nonzero(slack > 1e-12 * max(scale, 1e-300)))
    out["dissipation_max_violation"] = max(float(main), 0.0)
    out["dissipation_relative_violation"] = out["dissipation_max_violation"] / scale if scale > 0 else 0.0
    return out


def storage_check(tr: Trajectory, ss: StateSpace, controller: Controller, Y: np.ndarray,
                  input_free: bool) -> dict[str, Any]:
    """How the paper's closed-loop storage W behaves along the run."""
    if controller.type == "cascade_higs":
        return {"storage_W": "not defined here for a cascade (the paper's W is for a multi-HIGS)"}
    Y = np.asarray(Y, float)
    try:
        Yi = np.linalg.inv(Y)
    except np.linalg.LinAlgError:
        return {"storage_W": "certificate Y is singular"}
    x, xh = tr.x, tr.x_h
    Kinv = 1.0 / np.asarray(controller.k_h, float)
    W = 0.5 * np.einsum("ki,ij,kj->k", x, Yi, x) + 0.5 * np.sum(Kinv * xh ** 2, axis=1) \
        - np.einsum("ki,ij,kj->k", xh, ss.C, x)
    dW = np.diff(W)
    W0 = float(W[0]) if W.size else 0.0
    scale = max(abs(W0), float(np.max(np.abs(W), initial=0.0)), 1e-300)
    inc = float(np.max(dW, initial=0.0))
    covered = input_free and tr.engine == "continuous"
    return {
        "storage_W_start": W0, "storage_W_end": float(W[-1]) if W.size else 0.0,
        "storage_W_min": float(np.min(W, initial=np.inf)) if W.size else 0.0,
        "storage_W_max_increase": max(inc, 0.0),
        "storage_W_relative_max_increase": max(inc, 0.0) / scale,
        "storage_W_nonincreasing": bool(inc <= 1e-9 * scale),
        "storage_W_theorem_applies": covered,
        "storage_W_note": ("continuous loop without input: the paper's theorem says W never increases"
                           if covered else
                           "not covered by the theorem (sampled loop and/or external input): behaviour only"),
    }


def check_invariants(tr: Trajectory, ss: StateSpace, controller: Controller, *,
                     certificate_Y: np.ndarray | None = None, input_free: bool = False) -> dict[str, Any]:
    """All invariants of a closed-loop run as one JSON-ready dict."""
    out = {"engine": tr.engine}
    out.update(sector_check(tr, controller))
    out.update(dissipation_check(tr, controller))
    out["projections"] = int(tr.events)
    if certificate_Y is not None:
        out.update(storage_check(tr, ss, controller, certificate_Y, input_free))
    return out
