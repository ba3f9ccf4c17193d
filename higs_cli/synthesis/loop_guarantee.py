"""`design` with the loop certificate: a guarantee for plants that are not NI, and a second one for NI plants.

The loop certificate (:func:`higs_cli.loop.certify_loop`) holds for every omega_h at once, for the
plant model as given: the continuous HIGS loop, or the sampled loop (exact ZOH, the plant's sample
rate, delay and output limit) when the plant has an implementation block with a sample rate.
Where it does not cover the delivered gains, the continuous loop's fixed-omega_h certificate
(:mod:`higs_cli.loop.fixed_omega`) is tried at the delivered omega_h (:func:`check_delivered`): it
holds for that omega_h only, and says so (``LoopCheck.fixed_omega_h``).

Certified synthesis (a plant that is not NI, so the certificate is its only guarantee): the
certified gain range of the LMI's K_h direction bounds the K_h search *before* omega_h is tuned
(:func:`certified_cap`); the sweep then tunes omega_h for gains inside the certified set, and the
delivered pair is certified again (:func:`check_delivered`). Nothing is scaled after the sweep.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from higs_cli.controller import Controller
from higs_cli.errors import InputError, NegativeResult
from higs_cli.plant import Implementation, Plant
from higs_cli.verdicts import Guarantee, LoopVerdict

LOOP_GUARANTEES = {
    Guarantee.LOOP_CONTINUOUS: "asymptotic (exponential) stability for every omega_h guaranteed by the loop certificate "
                       "(Z = T - TKG + sNG SPR, W = x'Px - u'NCx + u'NK^-1u/2 decreasing) for the plant model as "
                       "given, continuous HIGS loop",
    Guarantee.LOOP_DISCRETE: "asymptotic (exponential) stability for every omega_h guaranteed by the loop certificate "
                     "(sampled loop: W(z) = z'Pz decreasing at every sample, sector and discrete dissipation "
                     "S-procedure) for the plant model as given, sampled loop (exact ZOH, its sample rate and "
                     "delay, integrate-then-project)",
    Guarantee.LOOP_CONTINUOUS_FIXED_OMEGA_H: "asymptotic (exponential) stability at the delivered omega_h only, "
                                             "guaranteed by the fixed-omega_h loop certificate (piecewise-quadratic V "
                                             "per mode and sub-sector, S-procedure on the sector and the gain-mode "
                                             "condition) for the plant model as given, continuous HIGS loop; the "
                                             "omega_h-free certificate does not cover these gains",
}


@dataclass(frozen=True)
class LoopCheck:
    """The loop certificate of the delivered controller (a summary of :class:`~higs_cli.loop.result.LoopCertificate`).

    ``certified_gain_scale`` is the certified range of the LMI's K_h direction that bounded the K_h
    search (certified synthesis), as a multiple of the LMI optimum; None when the range was not computed.
    ``margin``: the continuous certificate's SPR margin, or for the sampled loop the decrease of its
    W per sample (minus the largest eigenvalue of the decrease condition); for the fixed-omega_h
    certificate minus the largest decrease eigenvalue of its re-check in the plant's coordinates; None
    when not certified. ``fixed_omega_h``: the certificate that holds is the fixed-omega_h one, at the
    delivered omega_h only (the omega_h-free one does not cover the gains).
    """

    engine: str
    certified: bool
    margin: float | None
    reason: str
    certified_gain_scale: float | None = None
    bands: tuple[str, ...] = ()
    fixed_omega_h: bool = False
    lyapunov_class: str = ""  # the fixed-omega_h certificate's class (piecewise_quadratic / quartic)

    @property
    def key(self) -> str:
        return Guarantee.LOOP_CONTINUOUS_FIXED_OMEGA_H if self.fixed_omega_h else Guarantee.of_loop(self.engine)

    @property
    def covers(self) -> str:
        """What the certificate that holds covers, for notes."""
        if not self.fixed_omega_h:
            return "every omega_h"
        cls = f", {self.lyapunov_class.replace('_', '-')} Lyapunov function" if self.lyapunov_class else ""
        return f"the delivered omega_h only (fixed-omega_h certificate{cls})"

    def to_dict(self) -> dict[str, Any]:
        return {"engine": self.engine, "certified": self.certified, "margin": self.margin,
                "reason": self.reason, "certified_gain_scale_of_lmi_optimum": self.certified_gain_scale,
                "bands": list(self.bands),
                "certificate": "fixed_omega_h" if self.fixed_omega_h else "omega_h_free",
                "lyapunov_class": self.lyapunov_class or None}


def certificate_engine(plant: Plant, implementation: Implementation | None) -> str:
    """``discrete`` when the plant (or the options) give a real sample rate, else ``continuous``.

    A stand-in sweep rate is not the device's: the certificate is then for the continuous loop.
    """
    imp = plant.implementation.merged(implementation)
    return "discrete" if imp.sample_rate_hz is not None else "continuous"


def precheck(plant: Plant, verdict: str, summary: str = "") -> None:
    """Refuse a not-NI plant at once when no loop certificate can exist (A not Hurwitz, D != 0)."""
    ss = plant.ss
    why = ""
    if np.any(ss.D != 0):
        why = "D != 0"
    else:
        ev = np.linalg.eigvals(ss.A)
        if ev.size and np.max(ev.real) >= 0:
            why = "A is not Hurwitz (the loop certificate needs a strict decrease at u = 0)"
    if why:
        extra = f" ({summary})" if summary else ""
        raise NegativeResult(f"{plant.name}: certify verdict {verdict}{extra}; design refused: the HIGS stability "
                             f"theorem needs an NI plant and no loop certificate can exist ({why}). The force "
                             "option designs anyway, labeled 'no stability guarantee'")


def _certify(plant: Plant, ctype: str, k_h, engine: str, implementation: Implementation | None,
             gain_range: bool) -> Any:
    from higs_cli.loop import certify_loop

    probe = Controller(type=ctype, k_h=tuple(float(k) for k in k_h), omega_h=(1.0,) * len(k_h),
                       implementation=plant.implementation.merged(implementation))
    return certify_loop(plant, probe, engine=engine, gain_range=gain_range)


def certified_cap(plant: Plant, ctype: str, k_h, verdict: str, engine: str,
                  implementation: Implementation | None) -> tuple[float, Any]:
    """The certified gain range of the direction ``k_h``: the largest c <= 1 with c k_h certified.

    Raises
    ------
    NegativeResult
        cascade_higs, a plant the certificate does not apply to, or no certified scale at all.
    """
    if ctype == "cascade_higs":
        raise NegativeResult(f"{plant.name}: certify verdict {verdict}; the loop certificate does not cover "
                             "cascade_higs and the NI theorem needs an NI plant: design refused")
    try:
        cert = _certify(plant, ctype, k_h, engine, implementation, gain_range=True)
    except InputError as exc:  # e.g. a pole at the origin: the certificate does not apply
        raise NegativeResult(f"{plant.name}: certify verdict {verdict}; loop certificate not applicable "
                             f"({exc.expected}): design refused") from None
    c = cert.certified_gain_scale
    if cert.certified:
        c = 1.0 if c is None else float(c)
    if c is None or not c > 0:
        raise NegativeResult(f"{plant.name}: certify verdict {verdict}; no loop certificate ({engine} engine) for "
                             f"any scale of K_h ({cert.reason}): design refused (the force option designs anyway)")
    return min(1.0, float(c)), cert


def check_delivered(plant: Plant, ctrl: Controller, engine: str, implementation: Implementation | None,
                    gain_scale: float | None = None) -> LoopCheck | None:
    """The loop certificate of the delivered gains (None where it does not apply: cascade, pole at 0)."""
    if ctrl.type == "cascade_higs" or plant.ss is None:
        return None
    try:
        cert = _certify(plant, ctrl.type, ctrl.k_h, engine, implementation, gain_range=False)
    except InputError:
        return None
    bands = tuple(f"band {b.lo_rad_s:.4g}..{b.hi_rad_s:.4g} rad/s carried by the {b.carrier} multiplier "
                  f"({'sector / circle-criterion part' if b.carrier == 'tau' else 'HIGS dissipation part'})"
                  for b in cert.bands)
    margin = cert.spr_margin if cert.spr_margin is not None else \
        (None if cert.decrease_max_eig is None else -float(cert.decrease_max_eig))
    if not cert.certified and engine == "continuous":
        fixed = _fixed_omega_check(plant, ctrl, engine, cert.reason, gain_scale)
        if fixed is not None:
            return fixed
    return LoopCheck(engine=engine, certified=bool(cert.certified), margin=margin if cert.certified else None,
                     reason=str(cert.reason), certified_gain_scale=gain_scale, bands=bands)


def _fixed_omega_check(plant: Plant, ctrl: Controller, engine: str, free_reason: str,
                       gain_scale: float | None) -> LoopCheck | None:
    """The fixed-omega_h certificate of the delivered (K_h, omega_h), when it holds (else None).

    Only the delivered omega_h is certified (no scales, no range): the claim is for that controller."""
    from higs_cli.loop.fixed_omega import certify_fixed_omega
    from higs_cli.loop.problem import loop_data

    om = np.asarray(ctrl.omega_h, float)
    if om.size != len(ctrl.k_h) or not np.all(om > 0):
        return None
    fx = certify_fixed_omega(loop_data(plant.ss, plant.source_file or plant.name), np.asarray(ctrl.k_h, float),
                             om, om)
    if not fx.verdict == LoopVerdict.CERTIFIED:
        return None
    classes = dict(zip(fx.scales_certified, fx.scale_classes))
    return LoopCheck(engine=engine, certified=True, margin=-float(fx.plant_check.decrease_max_eig),
                     reason=f"omega_h-free certificate: {free_reason}", certified_gain_scale=gain_scale,
                     fixed_omega_h=True, lyapunov_class=classes.get(1.0, fx.scale_classes[0] if fx.scale_classes else ""))
