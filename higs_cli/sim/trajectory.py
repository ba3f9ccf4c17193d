"""The time series a simulation engine returns (shared by the discrete and continuous engines)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MODE_INTEGRATOR = 0
MODE_GAIN = 1


@dataclass(frozen=True)
class Trajectory:
    """One simulated run.

    ``x_h``/``e``/``mode`` have one column per HIGS element: the channels of a multi-HIGS, or
    (H1, H2) for a cascade; zero columns for an open-loop run.
    """

    t: np.ndarray               # (N,) seconds
    x: np.ndarray               # (N, n) plant state
    y: np.ndarray               # (N, p) plant output
    u: np.ndarray               # (N, m) plant input = HIGS output + w(t)
    w: np.ndarray               # (N, m) scenario input signal
    x_h: np.ndarray             # (N, n_h) HIGS states
    e: np.ndarray               # (N, n_h) HIGS inputs
    mode: np.ndarray | None     # (N, n_h) int8, MODE_INTEGRATOR or MODE_GAIN
    engine: str                 # "discrete" | "continuous"
    diverged: bool = False
    events: int = 0             # mode switches (continuous engine) or projections (discrete)

    @property
    def steps(self) -> int:
        return int(self.t.size)
