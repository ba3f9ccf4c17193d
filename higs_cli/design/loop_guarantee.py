"""`design` with the loop certificate: a guarantee for plants that are not NI (or NI only within precision).

After the NI-based design, the loop of the designed controller is certified (:func:`higs_cli.loop.certify_loop`,
the sampled engine when the plant has a sample rate, else the continuous one). Certified: K_h as
designed. Not certified: the largest certified scale c K_h (the certificate covers every omega_h, so
the tuned omega_h stays). Neither: the old rule (refused unless forced).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from higs_cli.controller import Controller
from higs_cli.errors import NegativeResult
from higs_cli.plant import Plant
from higs_cli.verdicts import Guarantee, Verdict, join_guarantees

LOOP_GUARANTEES = {
    Guarantee.LOOP_CONTINUOUS: "asymptotic (exponential) stability for every omega_h guaranteed by the loop certificate "
                       "(Z = T - TKG + sNG SPR, W = x'Px - u'NCx + u'NK^-1u/2 decreasing) for the plant model as "
                       "given, continuous HIGS loop",
    Guarantee.LOOP_DISCRETE: "asymptotic (exponential) stability for every omega_h guaranteed by the loop certificate "
                     "(sampled loop: W(z) = z'Pz decreasing at every sample, sector and discrete dissipation "
                     "S-procedure) for the plant model as given, sampled loop (exact ZOH, its sample rate and "
                     "delay, integrate-then-project)",
}
BOTH = {join_guarantees(Guarantee.THEOREM, k): "two guarantees: asymptotic stability by the NI theorem (K_h^-1 - G(0) > 0 on a "
        "certified NI plant), and " + v for k, v in LOOP_GUARANTEES.items()}
NEARBY = {join_guarantees(Guarantee.NEARBY_PLANT, k): "two statements: the NI theorem for the nearby NI plant within the printed "
          "precision, and " + v for k, v in LOOP_GUARANTEES.items()}


def loop_wanted(verdict: str, plant: Plant) -> bool:
    """The loop certificate is tried for every model-based design (it is the only guarantee for not_ni)."""
    return plant.ss is not None and verdict in tuple(Verdict)


def precheck(plant: Plant, verdict: str, summary: str = "") -> None:
    """Refuse a not-NI plant at once when no loop certificate can exist (A not Hurwitz, D != 0, det A = 0)."""
    import numpy as np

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


def apply(plant: Plant, ctrl: Controller, guarantee: str, verdict: str, *, refuse: bool,
          allow_scale: bool = True) -> tuple[Controller, str, Any, list[str], list[str]]:
    """(controller, guarantee key, LoopCertificate or None, warnings, notes).

    ``refuse``: the plant is not NI and not forced, so without a loop certificate the design fails.
    ``allow_scale=False`` (a forced design): K_h stays as designed; the guarantee is the loop
    certificate's only if that K_h itself is certified.
    """
    from higs_cli.errors import InputError
    from higs_cli.loop import certify_loop, default_engine

    warnings: list[str] = []
    notes: list[str] = []
    if ctrl.type == "cascade_higs":
        if refuse:
            raise NegativeResult(f"{plant.name}: certify verdict {verdict}; the loop certificate does not cover "
                                 "cascade_higs and the NI theorem needs an NI plant: design refused")
        return ctrl, guarantee, None, warnings, notes
    engine = default_engine(plant, ctrl)
    try:
        cert = certify_loop(plant, ctrl, engine=engine)
    except InputError as exc:  # e.g. a pole at the origin: the certificate does not apply
        if refuse:
            raise NegativeResult(f"{plant.name}: certify verdict {verdict}; loop certificate not applicable "
                                 f"({exc.expected}): design refused") from None
        notes.append(f"loop certificate not applicable: {exc.expected}")
        return ctrl, guarantee, None, warnings, notes
    key = Guarantee.of_loop(engine)
    if not cert.certified and not allow_scale:
        notes.append(f"loop certificate ({engine}): the designed K_h is not certified ({cert.reason}); "
                     f"certified up to {cert.certified_gain_scale or 0:.4g} x K_h (forced design: K_h kept)")
        return ctrl, guarantee, cert, warnings, notes
    if not cert.certified:
        c = cert.certified_gain_scale
        if c is None or c <= 0:
            if refuse:
                raise NegativeResult(f"{plant.name}: certify verdict {verdict}; no loop certificate for any scale of "
                                     f"K_h ({cert.reason}): design refused (the force option designs anyway)")
            notes.append(f"loop certificate ({engine}): not certified ({cert.reason})")
            return ctrl, guarantee, cert, warnings, notes
        scaled = dataclasses.replace(ctrl, k_h=tuple(float(c * k) for k in ctrl.k_h))
        cert2 = certify_loop(plant, scaled, engine=engine, gain_range=False)
        if not cert2.certified:
            if refuse:
                raise NegativeResult(f"{plant.name}: certify verdict {verdict}; the scaled K_h could not be "
                                     "certified: design refused")
            return ctrl, guarantee, cert, warnings, notes
        warnings.append(f"K_h scaled by {c:.4g} to the largest certified scale of the designed K_h "
                        f"({', '.join(f'{k:.4g}' for k in ctrl.k_h)} -> {', '.join(f'{k:.4g}' for k in scaled.k_h)})")
        ctrl, cert = scaled, cert2
    notes.append(f"loop certificate ({engine} engine): certified, certified gain range up to "
                 f"{cert.certified_gain_scale if cert.certified_gain_scale is not None else 1.0:.4g} x K_h")
    # which multiplier carries each band replaces the per-band small-gain heuristic
    for b in cert.bands:
        notes.append(f"band {b.lo_rad_s:.4g}..{b.hi_rad_s:.4g} rad/s carried by the {b.carrier} multiplier "
                     f"({'sector / circle-criterion part' if b.carrier == 'tau' else 'HIGS dissipation part'})")
    if guarantee == Guarantee.NONE:
        warnings[:] = [w for w in warnings if not w.startswith("NO STABILITY GUARANTEE")]
        return ctrl, key, cert, warnings, notes
    # an NI-based guarantee keeps its key; the loop certificate is the second statement, in the notes and
    # in the controller file's design block (loop_guarantee)
    notes.append(f"second guarantee: {LOOP_GUARANTEES[key]}")
    ctrl = dataclasses.replace(ctrl, extra={**ctrl.extra, "loop_guarantee": LOOP_GUARANTEES[key]})
    return ctrl, guarantee, cert, warnings, notes
