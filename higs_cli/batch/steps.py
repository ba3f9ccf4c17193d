"""The steps `higs batch` runs on each plant: a small registry of plain functions.

A step is ``step(plant, context) -> dict`` of key numbers (JSON-ready scalars and short lists).
``context`` is a dict shared by the steps of *one* plant, in order, so ``design`` can reuse the
``certify`` result and ``simulate`` the designed controller; it never crosses process borders.

Outcomes
--------
A step returns normally: status ``ok``, unless it sets ``numbers["passed"] = False`` (then
``failed``, e.g. a certify verdict that does not match the plant's ``expect`` block).
A step raises :class:`StepSkipped`: status ``skipped`` (e.g. design on a plant that is not NI).
:class:`higs_cli.errors.NegativeResult` -> ``failed``; any other exception -> ``error``.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from higs_cli.plant import Plant
from higs_cli.verdicts import NO_NI_PLANT, is_ni

Step = Callable[[Plant, dict], dict]


class StepSkipped(Exception):
    """The step does not apply to this plant (reason in the message); not a failure."""


def _f(x: Any) -> float | None:
    """A finite float or None (JSON has no NaN)."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _floats(seq: Any) -> list[float | None]:
    return [_f(v) for v in np.ravel(np.asarray(seq, dtype=float))]


# ---------------------------------------------------------------- load (no analysis)
def step_load(plant: Plant, context: dict) -> dict:
    """Only read and validate the plant file; report its size. Cheap; used for smoke runs."""
    p, m = plant.shape
    return {"outputs": p, "inputs": m,
            "n_states": plant.ss.n_states if plant.ss is not None else None,
            "has_frd": plant.frd is not None}


# ---------------------------------------------------------------- certify
def step_certify(plant: Plant, context: dict) -> dict:
    """``higs_cli.ni.certify``: verdict, G(0), violation bands, failed checks.

    ``passed`` is the verdict matching ``expect.verdict`` when the plant has one, else the
    verdict being NI (strictly_ni or ni), as for ``higs certify``'s exit code.
    """
    from higs_cli.ni import certify

    res = certify(plant)
    context["certify"] = res
    verdict = str(res.verdict)
    expected = plant.expect.get("verdict")
    out: dict[str, Any] = {"verdict": verdict}
    g0 = getattr(res, "dc_gain", None)
    if g0 is not None:
        g0 = np.asarray(g0, dtype=float)
        if g0.ndim == 2 and g0.shape[0] == g0.shape[1] and g0.size:
            ev = np.linalg.eigvalsh(0.5 * (g0 + g0.T))
            out["dc_gain_sym_eig_min"] = _f(ev[0])
            out["dc_gain_sym_eig_max"] = _f(ev[-1])
            # the largest equal HIGS gain the stability condition K^-1 - G0 > 0 allows
            out["k_h_equal_max"] = _f(1.0 / ev[-1]) if ev[-1] > 0 else None
    bands = tuple(getattr(res, "violation_bands", ()) or ())
    out["violation_bands"] = len(bands)
    if bands:
        worst = min(bands, key=lambda b: b.worst)
        out["worst_violation"] = _f(worst.worst)
        out["worst_violation_at_rad_s"] = _f(worst.at_rad_s)
    checks = tuple(getattr(res, "checks", ()) or ())
    out["checks_failed"] = [str(c.name) for c in checks if not bool(c.passed)]
    cert = res.certificate if res.certificate is not None else getattr(res, "nearby_certificate", None)
    if cert is not None:
        out["certificate_form"] = str(cert.form)
        out["certificate_verified"] = bool(cert.verified)
        out["certificate_min_eig_Y"] = _f(cert.min_eig_Y)
        out["certificate_rel_residual"] = _f(cert.rel_residual)
        # the Lyapunov inequality residual relative to its natural size ||A|| ||Y||
        scale = _f(cert.lyap_scale)
        out["certificate_max_eig_lyap_rel"] = _f(cert.max_eig_lyap / scale) if scale else _f(cert.max_eig_lyap)
    if getattr(res, "nearby_distance", None) is not None:
        out["nearby_distance_precision_units"] = _f(res.nearby_distance)
    out["passed"] = verdict == expected if expected is not None else is_ni(verdict)
    return out


# ---------------------------------------------------------------- design
def step_design(plant: Plant, context: dict) -> dict:
    """``higs_cli.synthesis.design`` with default options: chosen K_h, omega_h, LMI margin."""
    cert = context.get("certify")
    if cert is not None and str(cert.verdict) in NO_NI_PLANT:
        raise StepSkipped(f"plant is not certified NI (certify verdict {cert.verdict}): no HIGS design")
    from higs_cli.synthesis import DesignOptions
    from higs_cli.synthesis import design_controller as design

    if plant.ss is not None and plant.expect.get("design") != "designed":
        from higs_cli.errors import NegativeResult
        from higs_cli.synthesis.core import _dc_gain_or_refuse

        try:  # the design theorem needs a finite G(0): a pole at s = 0 is outside it, like a non-NI plant
            _dc_gain_or_refuse(plant.ss, plant.name)
        except NegativeResult as exc:
            raise StepSkipped(f"design does not apply: {exc} (expect: {{design: designed}} makes this a failure)") \
                from None

    res = design(plant, DesignOptions(), certify_result=cert)
    context["design"] = res
    ctrl, lmi = res.controller, res.lmi
    out: dict[str, Any] = {"controller_type": ctrl.type, "k_h": _floats(ctrl.k_h),
                           "omega_h": _floats(ctrl.omega_h), "lmi_margin": _f(lmi.margin),
                           "lmi_status": str(lmi.status), "dc_gain_increase": _f(res.dc_gain_increase),
                           "guarantee": str(res.guarantee), "omega_method": str(res.omega_method)}
    sweep = res.sweep
    if sweep is not None and sweep.chosen is not None:
        out["sweep_runs"] = sweep.n_runs
        out["settling_time_s"] = _floats(sweep.settling_time_s[sweep.chosen])
        out["overshoot_pct"] = _floats(sweep.overshoot_pct[sweep.chosen])
    return out


def step_simulate(plant: Plant, context: dict) -> dict:
    """Re-run the designed controller with the full simulator (discrete engine) on the design's
    own scenario and sampling, open vs closed loop: settling times, overshoot, sector check.

    The design sweep predicted these numbers with its batch kernel; this step confirms them.
    """
    res_d = context.get("design")
    if res_d is None:
        if "design" in context.get("_skipped", ()):
            raise StepSkipped("no controller: design was skipped")
        raise StepSkipped("no controller: add the design step (--steps certify,design,simulate)")
    if plant.ss is None:
        raise StepSkipped("FRD-only plant: no model to simulate")
    from higs_cli.sim import simulate
    from higs_cli.sim.scenarios import Scenario

    # the scenario and sampling the design actually scored (slow plants get a slowed pulse train,
    # plants without a sample rate get the rate the design chose and wrote into the controller)
    scenario = res_d.scenario if res_d.scenario is not None else Scenario()
    res = simulate(plant, res_d.controller, scenario, engine="discrete",
                   implementation=res_d.controller.implementation)
    context["simulate"] = res

    def per_output(which: str, key: str) -> list[float | None]:
        return [_f(getattr(m, key, None)) for m in res.metrics.get(which, [])]

    inv = res.invariants or {}
    return {"sample_rate_hz": _f(res.sample_rate_hz), "steps": int(res.steps), "diverged": bool(res.diverged),
            "settling_time_open_s": per_output("open_loop", "settling_time_s"),
            "settling_time_closed_s": per_output("closed_loop", "settling_time_s"),
            "overshoot_open_pct": per_output("open_loop", "overshoot_pct"),
            "overshoot_closed_pct": per_output("closed_loop", "overshoot_pct"),
            "sector_max_violation": _f(inv.get("sector_max_violation")),
            "dissipation_max_violation": _f(inv.get("dissipation_max_violation")),
            "passed": not bool(res.diverged)}


STEPS: dict[str, Step] = {
    "load": step_load,
    "certify": step_certify,
    "design": step_design,
    "simulate": step_simulate,
}
STEP_ORDER = ("load", "certify", "design", "simulate")


def parse_steps(text: str) -> tuple[str, ...]:
    """``"certify,design"`` -> ``("certify", "design")`` in canonical order; ValueError if unknown."""
    names = [s.strip() for s in text.split(",") if s.strip()]
    if not names:
        raise ValueError("no steps given")
    bad = [n for n in names if n not in STEPS]
    if bad:
        raise ValueError(f"unknown step {bad[0]!r}; expected a comma list of {', '.join(STEP_ORDER)}")
    return tuple(n for n in STEP_ORDER if n in names)
