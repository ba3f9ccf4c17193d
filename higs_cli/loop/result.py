"""Result types of the loop certificate: frozen dataclasses, JSON-ready through ``to_dict``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from higs_cli.ni.result import Check
from higs_cli.verdicts import LoopVerdict

THEOREM = {
    "continuous": ("loop certificate (continuous HIGS loop): W(x, u) = x'Px - u'NCx + u'NK^-1u/2 decreases "
                   "along every solution on the sector set (sector and NNI dissipation S-procedure, "
                   "Z(s) = T - TKG(s) + sNG(s) SPR); global exponential stability for every omega_h"),
    "discrete": ("loop certificate (sampled HIGS loop, integrate-then-project): W(z) = z'Pz decreases "
                 "at every sample (sector at k and k+1 and discrete dissipation S-procedure); global "
                 "exponential stability for every omega_h at this sample rate and delay"),
}


@dataclass(frozen=True)
class BandCarrier:
    """A frequency band and the multiplier whose share of He Z is the larger there."""

    lo_rad_s: float
    hi_rad_s: float
    carrier: str  # "tau" (sector, circle-criterion part) or "nu" (NNI dissipation part)
    min_tau_share: float
    min_nu_share: float

    def to_dict(self) -> dict[str, Any]:
        return {"lo_rad_s": self.lo_rad_s, "hi_rad_s": self.hi_rad_s, "carrier": self.carrier,
                "min_tau_share": self.min_tau_share, "min_nu_share": self.min_nu_share}


@dataclass(frozen=True)
class LoopCertificate:
    """Is the loop with this HIGS (every omega_h) stable? With the evidence.

    ``tau``/``nu`` are in the plant's units (nu in seconds); for the sampled engine ``tau`` is the
    sector multiplier at k+1 and ``nu`` the discrete-dissipation multiplier (all of them in
    ``multipliers_all``). ``P`` is the Lyapunov matrix in the plant's own coordinates.
    """

    plant: str
    verdict: LoopVerdict
    engine: str
    k_h: tuple[float, ...]
    tau: tuple[float, ...]
    nu: tuple[float, ...]
    spr_margin: float | None
    spr_margin_at_rad_s: float | None
    certified_gain_scale: float | None
    gain_mode_limit_scale: float | None  # c beyond which A + c B K C is not Hurwitz (no certificate can exist)
    checks: tuple[Check, ...]
    P_min_eig: float | None
    decrease_max_eig: float | None
    reason: str
    theorem: str
    P: np.ndarray | None = None
    bands: tuple[BandCarrier, ...] = ()
    multipliers_all: dict[str, Any] = field(default_factory=dict)
    sample_rate_hz: float | None = None
    delay_samples: int | None = None
    saturation: str = ""
    notes: tuple[str, ...] = ()
    storage: Any = None  # the certificate's W, see higs_cli.loop.storage (not serialized)
    plant_check: Any = None  # higs_cli.loop.recheck.PlantCheck of the published certificate (None: none)
    gain_scales_checked: tuple[float, ...] = ()  # every scale whose full certificate was built and re-checked
    fixed_omega_h: Any = None  # higs_cli.loop.fixed_omega.FixedOmegaCertificate when asked for

    @property
    def certified(self) -> bool:
        return self.verdict == LoopVerdict.CERTIFIED

    def to_dict(self) -> dict[str, Any]:
        """The ``loop`` object of the JSON output (exactly the documented keys)."""
        return {
            "verdict": str(self.verdict),
            "engine": self.engine,
            "multipliers": {"tau": list(self.tau), "nu": list(self.nu)},
            "spr_margin": self.spr_margin,
            "spr_margin_at_rad_s": self.spr_margin_at_rad_s,
            "certified_gain_scale": self.certified_gain_scale,
            "checks": [c.to_dict() for c in self.checks],
            "P_min_eig": self.P_min_eig,
            "decrease_max_eig": self.decrease_max_eig,
            "plant_coordinates": None if self.plant_check is None else self.plant_check.to_dict(),
            "fixed_omega_h": None if self.fixed_omega_h is None else self.fixed_omega_h.to_dict(),
        }

    def run_note(self, traj: Any, **kw: Any) -> str:
        """What W did along a simulated run, as a note (:func:`higs_cli.loop.runs.run_note`)."""
        from higs_cli.loop.runs import run_note

        return run_note(self, traj, **kw)

    def evidence(self) -> dict[str, Any]:
        """Everything else (the ``loop_evidence`` JSON object)."""
        return {
            "plant": self.plant, "k_h": list(self.k_h), "reason": self.reason, "theorem": self.theorem,
            "gain_mode_limit_scale": self.gain_mode_limit_scale,
            "P": None if self.P is None else self.P.tolist(),
            "bands": [b.to_dict() for b in self.bands], "multipliers_all": self.multipliers_all,
            "sample_rate_hz": self.sample_rate_hz, "delay_samples": self.delay_samples,
            "saturation": self.saturation, "notes": list(self.notes),
            "gain_scales_checked": list(self.gain_scales_checked),
        }
