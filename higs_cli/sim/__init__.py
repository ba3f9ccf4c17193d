"""Closed-loop simulation of plants with HIGS controllers (discrete and continuous engines)."""

from __future__ import annotations

from typing import Any

__all__ = ["simulate", "SimResult", "sweep", "SweepResult", "simulate_discrete", "output_metrics",
           "OutputMetrics", "Scenario", "Trajectory"]


def __getattr__(name: str) -> Any:
    # lazy: importing higs_cli.sim must not pull in numba/scipy
    if name in ("simulate", "SimResult"):
        from higs_cli.sim import engine
        return getattr(engine, name)
    if name in ("sweep", "SweepResult"):
        from higs_cli.sim import batch
        return getattr(batch, name)
    if name == "simulate_discrete":
        from higs_cli.sim.discrete import simulate_discrete
        return simulate_discrete
    if name in ("output_metrics", "OutputMetrics"):
        from higs_cli.sim import metrics
        return getattr(metrics, name)
    if name == "Scenario":
        from higs_cli.sim.scenarios import Scenario
        return Scenario
    if name == "Trajectory":
        from higs_cli.sim.trajectory import Trajectory
        return Trajectory
    raise AttributeError(f"module 'higs_cli.sim' has no attribute {name!r}")
