"""Time responses of the chosen design, the open loop and an optional reference design.

Runs the full simulation API (:func:`higs_cli.sim.simulate`, discrete engine, the design's
implementation), independently of the sweep's batch kernel; the design's own run is the one of
:attr:`higs_cli.synthesis.result.Delivered.run`, so the table repeats the delivered figures.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from higs_cli.controller import Controller
from higs_cli.errors import NegativeResult
from higs_cli.plant import Plant
from higs_cli.sim.scenarios import Scenario


@dataclass(frozen=True)
class Comparison:
    scenario: Scenario
    designed: Any                 # SimResult of the chosen design (open loop inside)
    reference: Any | None         # SimResult of the reference design, None if absent or diverged
    reference_controller: Controller | None
    reference_name: str = ""
    reference_error: str = ""

    def rows(self) -> list[dict[str, Any]]:
        """One row per (design, output): peak, settling time, overshoot, IAE, final value, DC-gain rise.

        ``peak`` and ``dc_gain_ratio`` (closed- over open-loop DC gain of that output, positive
        feedback in gain mode) show the trade-off: a HIGS loop settles faster but holds a larger
        static displacement and can peak higher than the open loop.
        """
        out = []

        def add(label: str, metrics: list, res: Any) -> None:
            dc = None if res is None else getattr(res, "dc_gain_change", None)
            ratio = None if dc is None else list(dc["diagonal_ratio"])
            for i, m in enumerate(metrics):
                out.append({"design": label, "output": m.output, "peak": m.peak, "settling_time_s": m.settling_time_s,
                            "overshoot_pct": m.overshoot_pct, "iae": m.iae, "final_value": m.final_value,
                            "settled": m.settled,
                            "dc_gain_ratio": 1.0 if res is None else (float(ratio[i]) if ratio and i < len(ratio)
                                                                      else None)})

        add("open loop", self.designed.metrics["open_loop"], None)
        add("designed", self.designed.metrics["closed_loop"], self.designed)
        if self.reference is not None:
            add(self.reference_name or "reference", self.reference.metrics["closed_loop"], self.reference)
        return out

    def worst_settling(self, which: str) -> float | None:
        res = self.designed if which == "designed" else self.reference
        if res is None:
            return None
        vals = [m.settling_time_s for m in res.metrics["closed_loop"]]
        return None if any(v is None for v in vals) else max(vals)

    def to_dict(self) -> dict[str, Any]:
        return {"scenario": self.scenario.to_dict(), "rows": self.rows(),
                "reference": None if self.reference_controller is None else {
                    "name": self.reference_name, **self.reference_controller.to_dict(),
                    "error": self.reference_error or None},
                "worst_settling_s": {"designed": self.worst_settling("designed"),
                                     "reference": self.worst_settling("reference")}}


def compare_designs(plant: Plant, controller: Controller, scenario: Scenario,
                    reference: Controller | None = None, reference_name: str = "", *,
                    designed: Any = None) -> Comparison:
    """Simulate the chosen design (and ``reference``) on ``scenario`` with the design's implementation.

    ``designed``: the design's run already made (``DesignResult.delivered.run``), reused as it is so
    that the comparison shows the very figures the design reports.
    """
    from higs_cli.sim import simulate

    imp = controller.implementation
    if designed is None:
        designed = simulate(plant, controller, scenario, implementation=imp)
    ref_res, err = None, ""
    if reference is not None:
        try:
            ref_res = simulate(plant, reference, scenario, implementation=imp)
        except NegativeResult as exc:   # a diverging reference is a finding, not a failure of the design
            err = str(exc)
    return Comparison(scenario=scenario, designed=designed, reference=ref_res, reference_controller=reference,
                      reference_name=reference_name or (reference.name if reference else ""), reference_error=err)
