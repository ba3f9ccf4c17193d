"""Result types of ``higs fit``: frozen dataclasses, JSON-ready through ``to_dict``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from higs_cli.plant import Plant


@dataclass(frozen=True)
class FitPole:
    """One fitted mode: natural frequency (rad/s) and damping ratio (0 = lossless).

    A first-order term ``a / (s + a)`` is listed with ``freq_rad_s = a`` and ``zeta = 1``; a
    rigid body (double pole at the origin) with ``freq_rad_s = 0`` and ``zeta = 0``.
    """

    freq_rad_s: float
    zeta: float
    kind: str = "mode"   # "mode" | "real" | "rigid_body"

    def to_dict(self) -> dict[str, Any]:
        return {"freq_rad_s": self.freq_rad_s, "zeta": self.zeta, "kind": self.kind}


@dataclass(frozen=True)
class FitResult:
    """Everything ``fit_frd`` found: the NI model (``plant.ss``) next to the data (``plant.frd``)."""

    plant: Plant
    method: str
    order: int
    poles: tuple[FitPole, ...]
    misfit: dict[str, Any]
    data_not_ni_bands: list[dict[str, Any]]
    certify: Any
    model_file: str | None = None
    order_rule: str = ""
    vf: dict[str, Any] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    model_response: np.ndarray | None = None      # the NI model at the data points (nf, p, m)
    unconstrained_response: np.ndarray | None = None  # the VF fit without NI (same poles)
    timings_s: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        cert = self.certify
        c = cert.to_dict() if hasattr(cert, "to_dict") else {"verdict": None}
        return {
            "model_file": self.model_file,
            "method": self.method,
            "order": self.order,
            "poles": [p.to_dict() for p in self.poles],
            "misfit": self.misfit,
            "data_not_ni_bands": list(self.data_not_ni_bands),
            "certify": c,
            "order_rule": self.order_rule,
            "vf": dict(self.vf),
            "n_states": self.plant.ss.n_states if self.plant.ss is not None else None,
            "notes": list(self.notes),
            "timings_s": dict(self.timings_s),
        }
