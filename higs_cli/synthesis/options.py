"""Options of ``higs design`` (core form; the shell fills them from the command line)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from higs_cli.errors import ArgumentError
from higs_cli.plant import Implementation
from higs_cli.sim.scenarios import Scenario
from higs_cli.synthesis.lmi import OBJECTIVES
from higs_cli.synthesis.resonance import GRID_POINTS, GRID_SPAN
from higs_cli.synthesis.sweep import METRICS

# Gain scalings swept jointly with omega_h when K_h is not fixed (fractions of the LMI optimum).
DEFAULT_FRACTIONS = (0.4, 0.6, 0.8, 1.0)


@dataclass(frozen=True)
class DesignOptions:
    """What to design and how.

    ``objective`` / ``gain_fraction`` left at None means: K_h along the max-min direction
    (equal gains) and its scaling swept jointly with omega_h over ``gain_fractions``. Giving
    either fixes K_h, and only omega_h is swept. ``grid`` (one tuple of omega_h values per
    channel, or a single tuple for all) replaces the default grid around k_h times each channel's
    first resonance. ``omega_h`` fixes omega_h (no sweep).

    Parameters
    ----------
    ctrl_type : str, optional
        ``higs``, ``multi_higs`` or ``cascade_higs`` (default: ``higs`` for SISO, else ``multi_higs``).
    objective, gain_fraction, margin, max_dc_gain_increase, min_gain
        How K_h is chosen from the LMI ``K_h^-1 - G(0) > margin I`` (see the class notes above).
    grid, grid_points, grid_span, gain_fractions, omega_h, refine_rounds
        The omega_h sweep (or a fixed ``omega_h``).
    scenario, adapt_scenario, metric, weights, max_overshoot
        What the sweep simulates and how it scores a run.
    force : bool
        Design for a plant certified ``not_ni`` too (labelled: no stability guarantee).
    implementation : Implementation, optional
        Overrides the plant's sample rate, delay and output limit.
    """

    ctrl_type: str | None = None
    objective: str | None = None
    gain_fraction: float | None = None
    margin: float = 0.0
    max_dc_gain_increase: float = 3.0
    min_gain: float | None = None
    grid: tuple[tuple[float, ...], ...] | None = None
    grid_points: int = GRID_POINTS
    grid_span: tuple[float, float] = GRID_SPAN
    gain_fractions: tuple[float, ...] = DEFAULT_FRACTIONS
    omega_h: tuple[float, ...] | None = None
    # The paper's experiment (10 Hz pulse train, amplitude 0.1, 0.2 s). With adapt_scenario, plants
    # whose first resonance is below 1 kHz get it slowed down (frequency and duration scaled
    # together) to first resonance / 100; DesignResult.scenario is what was actually scored.
    scenario: Scenario = field(default_factory=Scenario)
    adapt_scenario: bool = True
    metric: str = "settling"
    weights: tuple[float, float, float] = (1.0, 1.0, 1.0)
    max_overshoot: float | None = None
    refine_rounds: int = 3
    force: bool = False
    implementation: Implementation | None = None

    @property
    def gains_fixed(self) -> bool:
        return self.objective is not None or self.gain_fraction is not None

    def validate(self) -> "DesignOptions":
        """Raise :class:`~higs_cli.errors.ArgumentError` (exit 2) naming the bad field; return self."""
        if self.ctrl_type not in (None, "higs", "multi_higs", "cascade_higs"):
            raise ArgumentError("ctrl_type", f"expected higs, multi_higs or cascade_higs, got {self.ctrl_type!r}")
        if self.objective is not None and self.objective not in OBJECTIVES:
            raise ArgumentError("objective", f"expected one of {', '.join(OBJECTIVES)}, got {self.objective!r}")
        if self.gain_fraction is not None and not 0.0 < self.gain_fraction <= 1.0:
            raise ArgumentError("gain_fraction", f"expected a number in (0, 1], got {self.gain_fraction:g}")
        if not (math.isfinite(self.margin) and self.margin >= 0.0):
            raise ArgumentError("margin", f"expected a number >= 0, got {self.margin:g}")
        x = self.max_dc_gain_increase
        if math.isnan(x) or x <= 1.0:
            raise ArgumentError("max_dc_gain_increase", f"expected a number > 1 (or inf), got {x:g}")
        if self.min_gain is not None and not (math.isfinite(self.min_gain) and self.min_gain > 0):
            raise ArgumentError("min_gain", f"expected a number > 0, got {self.min_gain:g}")
        if self.metric not in METRICS:
            raise ArgumentError("metric", f"expected one of {', '.join(METRICS)}, got {self.metric!r}")
        if len(self.weights) != 3 or any(not (math.isfinite(w) and w >= 0) for w in self.weights) \
                or sum(self.weights) == 0:
            raise ArgumentError("weights", "expected three numbers >= 0 (settling, overshoot, iae), not all 0")
        if self.max_overshoot is not None and not (math.isfinite(self.max_overshoot) and self.max_overshoot >= 0):
            raise ArgumentError("max_overshoot", f"expected a percentage >= 0, got {self.max_overshoot:g}")
        sc = self.scenario
        if sc.kind not in ("pulse", "step"):
            raise ArgumentError("scenario", f"expected pulse or step, got {sc.kind!r}")
        for name, v in (("scenario.duration_s", sc.duration_s), ("scenario.frequency_hz", sc.frequency_hz),
                        ("scenario.amplitude", sc.amplitude)):
            if not (math.isfinite(v) and v > 0):
                raise ArgumentError(name, f"expected a number > 0, got {v:g}")
        if not 2 <= self.grid_points <= 200:
            raise ArgumentError("grid_points", f"expected 2 to 200, got {self.grid_points}")
        lo, hi = self.grid_span
        if not (0 < lo < hi and math.isfinite(hi)):
            raise ArgumentError("grid_span", f"expected 0 < low < high, got {lo:g}..{hi:g}")
        if self.grid is not None:
            for g in self.grid:
                if len(g) == 0 or any(not (math.isfinite(v) and v > 0) for v in g):
                    raise ArgumentError("grid", "expected omega_h values > 0 (rad/s)")
        if not self.gain_fractions or any(not 0 < f <= 1 for f in self.gain_fractions):
            raise ArgumentError("gain_fractions", "expected fractions in (0, 1]")
        if self.omega_h is not None and any(not (math.isfinite(v) and v >= 0) for v in self.omega_h):
            raise ArgumentError("omega_h", "expected omega_h values >= 0 (rad/s)")
        if not 0 <= self.refine_rounds <= 10:
            raise ArgumentError("refine_rounds", f"expected 0 to 10 rounds, got {self.refine_rounds}")
        return self

    def to_dict(self) -> dict[str, Any]:
        return {"ctrl_type": self.ctrl_type, "objective": self.objective, "gain_fraction": self.gain_fraction,
                "margin": self.margin, "max_dc_gain_increase": self.max_dc_gain_increase,
                "min_gain": self.min_gain, "grid": self.grid, "grid_points": self.grid_points,
                "grid_span": self.grid_span, "gain_fractions": self.gain_fractions, "omega_h": self.omega_h,
                "scenario": self.scenario.to_dict(), "adapt_scenario": self.adapt_scenario, "metric": self.metric, "weights": self.weights,
                "max_overshoot": self.max_overshoot, "refine_rounds": self.refine_rounds, "force": self.force}
