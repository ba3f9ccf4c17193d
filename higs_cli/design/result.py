"""Result types of ``higs design`` and the controller file it writes (pure: text, no I/O)."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from higs_cli.controller import Controller
from higs_cli.design.lmi import LmiResult
from higs_cli.design.loop_guarantee import BOTH as _LOOP_BOTH
from higs_cli.design.loop_guarantee import LOOP_GUARANTEES as _LOOP
from higs_cli.design.loop_guarantee import NEARBY as _LOOP_NEARBY
from higs_cli.design.small_gain import NOTE as SMALL_GAIN_NOTE
from higs_cli.design.small_gain import SmallGainBand
from higs_cli.display import Display
from higs_cli.verdicts import Guarantee, join_guarantees

GUARANTEES = {
    Guarantee.THEOREM: "asymptotic stability guaranteed (K_h^-1 - G(0) > 0 on a certified NI plant)",
    Guarantee.NEARBY_PLANT: "stability guaranteed for the nearby NI plant within the printed precision, "
                            "not for the model as printed",
    Guarantee.NONE: "no stability guarantee (plant not certified NI; designed with force)",
    Guarantee.DATA_ONLY: "no stability guarantee: measured data alone support no stability theorem (they show NI "
                         "on the measured band only, and say nothing about G(0) or beyond the band); fit an NI "
                         "model (higs fit, or higs design --fit) for a guarantee on the model",
    Guarantee.FITTED_MODEL: "asymptotic stability guaranteed for the fitted NI model (K_h^-1 - G(0) > 0 on the "
                            "certified model), not for the measured device: the model matches the data only "
                            "to the reported misfit",
}
GUARANTEES.update(_LOOP)
GUARANTEES.update(_LOOP_BOTH)
GUARANTEES.update(_LOOP_NEARBY)
# `higs design --fit` (higs_cli.fit.design_fit): the same statements, for the fitted model only
GUARANTEES.update({join_guarantees(Guarantee.FITTED_MODEL, k): "for the fitted NI model, not for the measured "
                   "device (the model matches the data only to the reported misfit): " + v
                   for k, v in {**_LOOP, **_LOOP_BOTH}.items()})


def fitted_guarantee(key: str) -> str:
    """The guarantee key of a design on a fitted model: the same guarantee, stated for the model."""
    if key == Guarantee.THEOREM:
        return Guarantee.FITTED_MODEL
    fitted = join_guarantees(Guarantee.FITTED_MODEL, key)
    return fitted if fitted in GUARANTEES else key


@dataclass(frozen=True)
class SweepOutcome:
    """Every point the sweep ran (rows), its metrics per output, score and rejection reason."""

    method: str                      # "time_domain" | "frd_describing_function"
    metric: str
    weights: tuple[float, float, float]
    max_overshoot: float | None
    layout: str                      # "product" | "common-ratio" | "frd"
    grid: tuple[tuple[float, ...], ...]
    gain_fractions: tuple[float, ...]
    fraction: np.ndarray             # (N,)
    k_h: np.ndarray                  # (N, c)
    omega_h: np.ndarray              # (N, c)
    stage: np.ndarray                # (N,) 0 coarse, r refinement round r
    settling_time_s: np.ndarray      # (N, p)
    overshoot_pct: np.ndarray        # (N, p)
    iae: np.ndarray                  # (N, p)
    scores: np.ndarray               # (N,) NaN where rejected
    reasons: tuple[str, ...]         # "" where accepted
    chosen: int | None
    open_loop: dict[str, Any]
    context: dict[str, Any] = field(default_factory=dict)
    robustness: dict[str, Any] = field(default_factory=dict)   # {"0.02": {runs, worst_score, rejected}, ...}

    @property
    def n_runs(self) -> int:
        return int(self.fraction.size)

    def rejected_counts(self) -> dict[str, int]:
        return dict(Counter(r for r in self.reasons if r))

    def chosen_dict(self) -> dict[str, Any] | None:
        i = self.chosen
        if i is None:
            return None
        return {"index": i, "omega_h": self.omega_h[i], "k_h": self.k_h[i],
                "gain_fraction": float(self.fraction[i]), "score": float(self.scores[i]),
                "settling_time_s": self.settling_time_s[i], "overshoot_pct": self.overshoot_pct[i],
                "iae": self.iae[i], "stage": int(self.stage[i])}

    def to_dict(self) -> dict[str, Any]:
        pts = [{"omega_h": self.omega_h[i], "k_h": self.k_h[i], "gain_fraction": float(self.fraction[i]),
                "stage": int(self.stage[i]), "score": float(self.scores[i]),
                "settling_time_s": self.settling_time_s[i], "overshoot_pct": self.overshoot_pct[i],
                "iae": self.iae[i]} for i in range(self.n_runs)]
        rej = [{"omega_h": self.omega_h[i], "gain_fraction": float(self.fraction[i]), "reason": r}
               for i, r in enumerate(self.reasons) if r]
        return {
            "method": self.method, "metric": self.metric, "weights": list(self.weights),
            "max_overshoot_pct": self.max_overshoot, "layout": self.layout,
            "grid": {"omega_h": [list(g) for g in self.grid], "gain_fractions": list(self.gain_fractions)},
            "runs": self.n_runs, "scores": pts, "chosen": self.chosen_dict(),
            "rejected": {"count": len(rej), "by_reason": self.rejected_counts(), "points": rej},
            "open_loop": self.open_loop, "context": self.context, "robustness": self.robustness,
        }


@dataclass(frozen=True, repr=False)
class DesignResult(Display):
    """What ``higs design`` decided and why (``to_dict()`` gives it as JSON data).

    Attributes
    ----------
    controller : Controller
        The designed controller (``k_h``, ``omega_h``, implementation).
    lmi : LmiResult
        K_h from the LMI ``K_h^-1 - G(0) > 0``, with its margin checked after the solve.
    sweep : SweepOutcome or None
        The simulated omega_h sweep (None when omega_h was fixed or tuned from FRD data).
    certify_verdict, guarantee : str
        The plant's certify verdict and the stability guarantee it gives (``guarantee_text``).
    dc_gain_increase : float
        Rise of the DC gain from an input disturbance in gain mode, ``1/(1 - lambda_max(G0 K_h))``.
    warnings, notes : tuple of str
        What the user must know (warnings) and how the design was made (notes).
    """

    plant: str
    controller: Controller
    lmi: LmiResult
    sweep: SweepOutcome | None
    certify_verdict: str
    guarantee: str                   # key of GUARANTEES
    dc_gain_increase: float
    omega_method: str                # "time_domain_sweep" | "frd_describing_function" | "fixed"
    warnings: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    frd_tuning: Any = None
    scenario: Any = None             # the Scenario the sweep scored (None without a sweep)
    timings_s: dict[str, float] = field(default_factory=dict)
    small_gain: tuple[SmallGainBand, ...] = ()   # one per certify violation band (heuristic)

    @property
    def guarantee_text(self) -> str:
        return GUARANTEES[self.guarantee]

    def to_dict(self) -> dict[str, Any]:
        c = self.controller
        return {
            "plant": self.plant,
            "controller": {"type": c.type, "k_h": list(c.k_h), "omega_h": list(c.omega_h),
                           "implementation": c.to_dict().get("implementation")},
            "lmi": self.lmi.to_dict(),
            "sweep": self.sweep.to_dict() if self.sweep is not None else None,
            "certify_verdict": self.certify_verdict,
            "guarantee": self.guarantee, "guarantee_text": self.guarantee_text,
            "dc_gain_increase": self.dc_gain_increase,
            "omega_method": self.omega_method,
            "scenario": self.scenario.to_dict() if self.scenario is not None else None,
            "frd_tuning": self.frd_tuning.to_dict() if hasattr(self.frd_tuning, "to_dict") else self.frd_tuning,
            "warnings": list(self.warnings), "notes": list(self.notes), "timings_s": dict(self.timings_s),
            "small_gain": {"note": SMALL_GAIN_NOTE, "bands": [b.to_dict() for b in self.small_gain]},
        }


def _num(x: float) -> float:
    return float(f"{float(x):.10g}")


def controller_yaml(result: DesignResult, *, tool_version: str = "") -> str:
    """The controller file (format of ``configs/mems_2dof_paper.yaml``) with a ``design:`` block.

    Numbers carry 10 significant digits, enough that the file reproduces the checked margin.
    """
    import yaml

    c = result.controller
    sw = result.sweep
    chosen = sw.chosen_dict() if sw is not None else None
    design: dict[str, Any] = {
        "tool": f"higs design {tool_version}".strip(),
        "plant": result.plant,
        "certify_verdict": result.certify_verdict,
        "guarantee": result.guarantee_text,
        **({"loop_guarantee": c.extra["loop_guarantee"]} if "loop_guarantee" in c.extra else {}),
        "lmi_objective": result.lmi.objective,
        "lmi_margin": _num(result.lmi.margin),
        "gain_fraction": _num(result.lmi.gain_fraction),
        "dc_gain_increase": _num(result.dc_gain_increase),
        "omega_method": result.omega_method,
    }
    if chosen is not None:
        design["metric"] = sw.metric
        design["score"] = _num(chosen["score"])
        design["scenario"] = sw.context.get("scenario", {})
    data: dict[str, Any] = {
        "name": c.name or f"{result.plant}_design",
        "description": f"higs design for {result.plant}: K_h by the LMI ({result.lmi.objective}), "
                       f"omega_h by {result.omega_method.replace('_', ' ')}",
        "controller": {"type": c.type, "k_h": [_num(v) for v in c.k_h], "omega_h": [_num(v) for v in c.omega_h]},
    }
    if c.implementation is not None:
        imp = c.implementation
        data["implementation"] = {"sample_rate_hz": imp.sample_rate_hz, "delay_samples": imp.delay,
                                  "output_limit": list(imp.output_limit) if imp.output_limit else None}
    data["design"] = design
    head = "# Written by `higs design`. The stability statement below is the tool's, with its reasons\n" \
           "# in the design report; K_h was checked independently after the LMI solve.\n"
    from higs_cli.io.serialize import to_jsonable

    return head + yaml.safe_dump(to_jsonable(data), sort_keys=False, default_flow_style=None, width=100)
