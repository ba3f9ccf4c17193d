"""Result types of ``higs design`` and the controller file it writes (pure: text, no I/O)."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from higs_cli.controller import Controller
from higs_cli.display import Display
from higs_cli.synthesis.lmi import LmiResult
from higs_cli.synthesis.loop_guarantee import LOOP_GUARANTEES as _LOOP
from higs_cli.synthesis.loop_guarantee import LoopCheck
from higs_cli.synthesis.small_gain import NOTE as SMALL_GAIN_NOTE
from higs_cli.synthesis.small_gain import SmallGainBand
from higs_cli.verdicts import KIND_RANK, MODEL_RANK, Guarantee, GuaranteeKind, GuaranteeModel, join_guarantees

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
LOOP_TEXT = _LOOP
FITTED_PREFIX = ("for the fitted NI model, not for the measured device (the model matches the data only to the "
                 "reported misfit): ")
# `higs design --fit` (higs_cli.fit.design_fit): the same statements, for the fitted model only
GUARANTEES.update({join_guarantees(Guarantee.FITTED_MODEL, k): FITTED_PREFIX + v for k, v in _LOOP.items()})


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


@dataclass(frozen=True)
class Delivered:
    """The figures of the delivered controller, computed once from it (the single source of every number
    the terminal, the reports, design.json and the controller file's ``design:`` block show).

    A model: one run of :func:`higs_cli.sim.simulate` (sampled engine, the controller's implementation,
    ``scenario``), exactly what ``higs simulate PLANT --controller FILE`` repeats. FRD data only: the
    describing-function closed loop of :func:`higs_cli.freq.loop.frequency_response`, what ``higs freq``
    repeats. ``outputs`` / ``open_loop``: one dict per output (``peak``, ``settling_time_s``, ...) or, for
    FRD, per channel (``open_loop_peak_db``, ``closed_loop_peak_db``, ``reduction_db``).
    """

    kind: str                                  # "time_domain" | "frequency_domain"
    engine: str                                # the simulate / freq engine: "discrete" | "continuous"
    sample_rate_hz: float | None
    sample_rate_source: str                    # "plant" | "options" | "stand-in" | "none"
    delay_samples: int
    scenario: Any = None                       # Scenario of the run (time domain)
    outputs: tuple[dict[str, Any], ...] = ()
    open_loop: tuple[dict[str, Any], ...] = ()
    worst_settling_s: float | None = None      # None: an output did not settle
    open_loop_worst_settling_s: float | None = None
    score: float | None = None                 # the sweep's metric, on this run
    lmi_margin: float = math.nan               # lambda_min(K^-1 - sym G(0)) of the delivered gains
    dc_gain_increase: float = math.nan         # 1/(1 - lambda_max(K^1/2 G0 K^1/2)) of the delivered gains
    run: Any = field(default=None, compare=False, repr=False)   # the SimResult / FreqResult (not serialized)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "engine": self.engine, "sample_rate_hz": self.sample_rate_hz,
                "sample_rate_source": self.sample_rate_source, "delay_samples": self.delay_samples,
                "scenario": None if self.scenario is None else self.scenario.to_dict(),
                "outputs": [dict(r) for r in self.outputs], "open_loop": [dict(r) for r in self.open_loop],
                "worst_settling_s": self.worst_settling_s,
                "open_loop_worst_settling_s": self.open_loop_worst_settling_s, "score": self.score,
                "lmi_margin": self.lmi_margin, "dc_gain_increase": self.dc_gain_increase}


@dataclass(frozen=True, repr=False)
class DesignResult(Display):
    """What ``higs design`` decided and why (``to_dict()`` gives it as JSON data).

    Attributes
    ----------
    controller : Controller
        The delivered controller (``k_h``, ``omega_h``, implementation).
    lmi : LmiResult
        K_h from the LMI ``K_h^-1 - G(0) > 0`` for the delivered gains, its margin checked after the solve.
    sweep : SweepOutcome or None
        The simulated omega_h sweep (None when omega_h was fixed or tuned from FRD data).
    certify_verdict, guarantee : str
        The plant's certify verdict and the key of its NI-based (or loop) guarantee (``guarantee_text``).
    guarantees : tuple of dict
        Every guarantee that holds, strongest first: ``{kind, engine, model, margin, text}``.
    delivered : Delivered
        Every figure of the delivered controller, from one run of it.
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
    scenario: Any = None             # the Scenario the sweep scored and the delivered run used
    timings_s: dict[str, float] = field(default_factory=dict)
    small_gain: tuple[SmallGainBand, ...] = ()   # one per certify violation band (heuristic)
    loop_check: LoopCheck | None = None          # the loop certificate of the delivered controller
    delivered: Delivered | None = None
    family: Any = None               # robust design: a FamilyDesign (higs_cli.synthesis.family_design)

    @property
    def guarantee_text(self) -> str:
        return GUARANTEES[self.guarantee]

    @property
    def guarantees(self) -> tuple[dict[str, Any], ...]:
        key = self.guarantee
        parts = str(key).split(join_guarantees("", ""))
        fitted = parts[0] == Guarantee.FITTED_MODEL
        base = parts[1] if fitted and len(parts) > 1 else parts[0]
        model = GuaranteeModel.FITTED_MODEL if fitted else GuaranteeModel.AS_GIVEN
        out: list[dict[str, Any]] = []
        lc = self.loop_check
        if lc is not None and lc.certified:
            text = LOOP_TEXT[lc.key]
            kind = GuaranteeKind.LOOP_CERTIFICATE_FIXED_OMEGA_H if lc.fixed_omega_h else GuaranteeKind.LOOP_CERTIFICATE
            out.append({"kind": kind, "engine": lc.engine, "model": model, "margin": lc.margin,
                        "text": FITTED_PREFIX + text if fitted else text})
        if base in (Guarantee.THEOREM, Guarantee.FITTED_MODEL):
            out.append({"kind": GuaranteeKind.NI_THEOREM, "engine": "continuous", "model": model, "margin": self.lmi.margin,
                        "text": GUARANTEES[Guarantee.FITTED_MODEL if fitted else Guarantee.THEOREM]})
        elif base == Guarantee.NEARBY_PLANT:
            out.append({"kind": GuaranteeKind.NI_THEOREM, "engine": "continuous", "model": GuaranteeModel.NEARBY_NI_PLANT,
                        "margin": self.lmi.margin, "text": GUARANTEES[Guarantee.NEARBY_PLANT]})
        elif base == Guarantee.DATA_ONLY and not out:
            out.append({"kind": GuaranteeKind.DATA_ONLY, "engine": "describing_function", "model": GuaranteeModel.MEASURED_DATA,
                        "margin": None, "text": GUARANTEES[Guarantee.DATA_ONLY]})
        if not out:
            out.append({"kind": GuaranteeKind.NONE, "engine": None, "model": GuaranteeModel.NONE, "margin": None,
                        "text": GUARANTEES[Guarantee.NONE]})
        out.sort(key=lambda g: (MODEL_RANK[g["model"]], KIND_RANK[g["kind"]]))
        return tuple(out)

    @property
    def headline(self) -> str:
        """The strongest guarantee that holds, as one sentence."""
        return self.guarantees[0]["text"]

    def to_dict(self) -> dict[str, Any]:
        c = self.controller
        return {
            "plant": self.plant,
            "controller": {"type": c.type, "k_h": list(c.k_h), "omega_h": list(c.omega_h),
                           "implementation": c.to_dict().get("implementation")},
            "guarantees": [dict(g) for g in self.guarantees],
            "delivered": None if self.delivered is None else self.delivered.to_dict(),
            "lmi": self.lmi.to_dict(),
            "sweep": self.sweep.to_dict() if self.sweep is not None else None,
            "certify_verdict": self.certify_verdict,
            "guarantee": self.guarantee, "guarantee_text": self.guarantee_text,
            "loop_check": None if self.loop_check is None else self.loop_check.to_dict(),
            "dc_gain_increase": self.dc_gain_increase,
            "omega_method": self.omega_method,
            "scenario": self.scenario.to_dict() if self.scenario is not None else None,
            "frd_tuning": self.frd_tuning.to_dict() if hasattr(self.frd_tuning, "to_dict") else self.frd_tuning,
            "warnings": list(self.warnings), "notes": list(self.notes), "timings_s": dict(self.timings_s),
            "small_gain": {"note": SMALL_GAIN_NOTE, "bands": [b.to_dict() for b in self.small_gain]},
            "family": None if self.family is None else self.family.to_dict(),
        }


def _num(x: float) -> float:
    return float(f"{float(x):.10g}")


def _opt_num(x: Any) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else _num(x)


def controller_yaml(result: DesignResult, *, tool_version: str = "") -> str:
    """The controller file (format of ``configs/mems_2dof_paper.yaml``) with a ``design:`` block.

    Every figure of the ``design:`` block is the delivered controller's (``result.delivered``).
    Numbers carry 10 significant digits, enough that the file reproduces the checked margin.
    """
    import yaml

    c = result.controller
    d = result.delivered
    design: dict[str, Any] = {
        "tool": f"higs design {tool_version}".strip(),
        "plant": result.plant,
        "certify_verdict": result.certify_verdict,
        "guarantee": result.headline,
        "guarantees": [{k: (_opt_num(v) if k == "margin" else v) for k, v in g.items() if k != "text"}
                       for g in result.guarantees],
        "lmi_objective": result.lmi.objective,
        "lmi_margin": _num(result.lmi.margin),
        "gain_fraction": _num(result.lmi.gain_fraction),
        "dc_gain_increase": _num(result.dc_gain_increase),
        "omega_method": result.omega_method,
    }
    if "loop_guarantee" in c.extra:
        design["loop_guarantee"] = c.extra["loop_guarantee"]
    if d is not None and d.kind == "time_domain":
        if result.sweep is not None:
            design["metric"] = result.sweep.metric
            design["score"] = _opt_num(d.score)
        design["worst_settling_s"] = _opt_num(d.worst_settling_s)
        design["open_loop_worst_settling_s"] = _opt_num(d.open_loop_worst_settling_s)
        design["scenario"] = d.scenario.to_dict()
    fd = result.family
    if fd is not None:  # robust design: the family certificate and the sampled worst case of this controller
        design["family"] = {"family_verdict": str(fd.certificate.family_verdict), "gain_scale": _num(fd.gain_scale),
                            "worst_settling_s": _opt_num(fd.worst_settling_s), "worst_member": fd.worst_member.label,
                            "members_simulated": len(fd.members)}
    if d is not None:
        design["sample_rate_source"] = d.sample_rate_source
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
    if d is not None and d.sample_rate_source == "stand-in":
        head += ("# implementation.sample_rate_hz is a STAND-IN (the plant file sets no rate; design.sample_rate_source):\n"
                 "# set the device's rate before running this controller; higs codegen refuses it without --sample-rate-hz.\n")
    from higs_cli.io.serialize import to_jsonable

    return head + yaml.safe_dump(to_jsonable(data), sort_keys=False, default_flow_style=None, width=100)
