"""Assemble the continuous-loop certificate (with its gain range and band carriers).

One answer: the verdict, the gain range and the checks describe the same certificate. A
certificate at a scale c >= 1 of K_h gives one at K_h (:mod:`higs_cli.loop.lower_gain`), so the
verdict is ``certified`` whenever some scale >= 1 is; every published certificate is re-checked in
the plant's own coordinates (:mod:`higs_cli.loop.recheck`), and one that holds only in the modal
coordinates it was found in is ``undecided``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from higs_cli.loop import lower_gain, recheck
from higs_cli.loop.continuous import ContinuousOutcome, band_carriers, certify_continuous, multipliers_spr
from higs_cli.loop.problem import LoopData, end_points, gain_mode_abscissa, gain_mode_limit, largest_scale
from higs_cli.loop.result import THEOREM, LoopCertificate
from higs_cli.loop.storage import Storage
from higs_cli.ni.result import Check
from higs_cli.plant import Plant
from higs_cli.verdicts import LoopVerdict

REL = 1e-3


@dataclass(frozen=True)
class _Cert:
    """A full certificate at scale c of K_h, in plant units, with its re-check in plant coordinates."""

    scale: float
    out: ContinuousOutcome
    tau: np.ndarray
    nu: np.ndarray  # s
    tau_p: np.ndarray  # plant units
    P: np.ndarray  # plant coordinates
    plant: recheck.PlantCheck


def _full(data: LoopData, k_h: np.ndarray, scale: float) -> tuple[ContinuousOutcome, _Cert | None]:
    out = certify_continuous(data, scale * k_h)
    if not out.certified:
        return out, None
    ly = out.lyap
    tau, tau_p = np.asarray(out.grid.tau, float), ly.tau_p / data.w0
    pc = recheck.continuous(data.ss, scale * k_h, tau, ly.nu, tau_p, ly.P)
    return out, _Cert(scale, out, tau, ly.nu, tau_p, ly.P, pc)


def _gain_range(data: LoopData, k_h: np.ndarray, cap: float, at_1: bool, checked: list[float]) -> _Cert | None:
    """The certificate at the largest scale the bisection finds (frequency test inside it), re-checked
    in plant coordinates; walks down by REL when the end point's full certificate fails."""
    if not data.hurwitz or cap <= 0:
        return None
    c = largest_scale(lambda s: s == 1.0 and at_1 or multipliers_spr(data, s * k_h, scan=False).spr_ok, cap, REL)
    for s in end_points(c, REL) if c > 0 else []:
        checked.append(float(s))
        _out, cert = _full(data, k_h, s)
        if cert is not None and cert.plant.passed:
            return cert
    return None


def _lyap_checks(out: ContinuousOutcome, label: str) -> list[Check]:
    ly = out.lyap
    if ly is None:
        return []
    s = ly.scaled
    return [Check(f"decrease LMI{label} (float64, coordinates where P = I)", s.decrease_max_eig < -s.tol_decrease,
                  s.decrease_max_eig, f"must be < -{s.tol_decrease:.2g}; relative {s.decrease_rel:.3g}; the search's "
                  "filter, the decision is the re-check in the plant's coordinates"),
            Check(f"positivity LMI{label} (float64, coordinates where P = I)", s.positivity_min_eig > s.tol_positivity,
                  s.positivity_min_eig, f"must be > {s.tol_positivity:.2g}; relative {s.positivity_rel:.3g}")]


def _spr_checks(data: LoopData, out: ContinuousOutcome, label: str) -> list[Check]:
    g, dec = out.grid, out.spr
    checks = []
    if g.grid_points:
        checks.append(Check("grid multipliers" + label + " (" + ("LP" if data.m == 1 else "SDP") + ")", g.t_grid > 0,
                            g.t_grid, f"min lambda_min He Z on {g.grid_points} frequencies, 0 and inf; {out.rounds} "
                            f"round(s) of cutting planes; solver status {g.status} (not trusted)"))
    if dec is not None:
        checks += [Check("He Z(0) > 0" + label, dec.at_zero > dec.tol, dec.at_zero, "He(T - T K G(0))"),
                   Check("He Z(inf) > 0" + label, dec.at_inf > dec.tol, dec.at_inf, "He(T + N C B)"),
                   Check("exact SPR test of Z = T - TKG + sNG" + label, dec.spr, dec.margin,
                         f"{len(dec.candidates)} Hamiltonian candidate(s) sign-checked, {len(dec.violations)} "
                         f"violation band(s), {dec.evaluations} evaluations; round-off level {dec.tol:.2g}"
                         + (f"; {dec.reason}" if dec.reason else ""))]
    return checks


def plant_check_row(pc: recheck.PlantCheck, what: str) -> Check:
    return Check(f"re-check in the plant's coordinates ({what})", pc.passed, pc.decrease_max_eig,
                 f"decrease LMI max eig {pc.decrease_max_eig:.3g} (< 0), positivity LMI min eig "
                 f"{pc.positivity_min_eig:.3g} (> 0), P min eig {pc.P_min_eig:.3g}; plant-file coordinates, "
                 f"diagonally scaled, {pc.precision}")


DERIVED_FAILED = "the certificate derived at c = 1 does not pass its re-check in the plant's coordinates"


def modal_only_reason(pc: recheck.PlantCheck) -> str:
    """The reason of an ``undecided`` verdict (both engines)."""
    return ("the certificate holds in the scaled modal coordinates it was found in, but its re-check in the "
            f"plant's coordinates fails (decrease max eig {pc.decrease_max_eig:.3g}, positivity min eig "
            f"{pc.positivity_min_eig:.3g}): nothing is proved either way")


def range_check(scale: float | None, found: bool, verdict: str, gain_range: bool, rel: float, limit: str) -> Check:
    """The "certified gain range" row (both engines): the range is proved by section 4 of the proof."""
    if found:
        what = f"largest c with c K_h certified (bisection, rel. {rel:g}; every smaller c follows from it)"
    elif verdict == LoopVerdict.CERTIFIED:
        what = "c = 1 certified; " + ("no full certificate at the scales above 1 tried" if gain_range
                                      else "larger scales not searched")
    else:
        what = "no scale certified"
    return Check("certified gain range along K_h", scale is not None and scale >= 1.0, scale, f"{what}; {limit}")


def continuous_certificate(plant: Plant, data: LoopData, k_h: np.ndarray, gain_range: bool) -> LoopCertificate:
    out1, cert1 = _full(data, k_h, 1.0)
    cap = gain_mode_limit(data, k_h)
    w0 = data.w0
    checks = [Check("A Hurwitz", data.hurwitz, data.spectral_abscissa_rad_s, "spectral abscissa, rad/s"),
              Check("gain-mode loop A + B K C Hurwitz (necessary)", cap > 1.0,
                    gain_mode_abscissa(data, k_h),
                    f"spectral abscissa, rad/s; stays Hurwitz for scales of K_h below {cap:.6g}")]
    ok1 = cert1 is not None and cert1.plant.passed
    checked: list[float] = [1.0] if out1.spr_ok else []
    # the range is searched when asked, and whenever the answer at 1 is not yet "certified" but could be
    rng = _gain_range(data, k_h, cap, ok1, checked) if gain_range or (out1.spr_ok and not ok1) else None
    notes: list[str] = []
    reason = ""
    if ok1:
        verdict, cert, decisive = LoopVerdict.CERTIFIED, cert1, out1
        scale = max(rng.scale, 1.0) if rng is not None else 1.0
        checks += _spr_checks(data, out1, "") + _lyap_checks(out1, "") + [plant_check_row(cert1.plant, "c = 1")]
    elif rng is not None and rng.scale >= 1.0:
        c = rng.scale
        tau, nu, tau_p, P = lower_gain.continuous(c, rng.tau, rng.nu, rng.tau_p, rng.P)
        pc = recheck.continuous(data.ss, k_h, tau, nu, tau_p, P)
        decisive = rng.out
        checks += _spr_checks(data, rng.out, f" at c = {c:.6g}") + _lyap_checks(rng.out, f" at c = {c:.6g}")
        checks += [plant_check_row(rng.plant, f"c = {c:.6g}"), plant_check_row(pc, "c = 1, derived")]
        why = out1.reason if cert1 is None else "its re-check in the plant's coordinates failed"
        notes.append(f"the Lyapunov step at c = 1 did not give a certificate ({why}); the certificate at c = 1 is "
                     f"derived from the one at c = {c:.6g} (same P and nu, tau and tau' times c: "
                     "docs/loop_certificate_proof.md, section 4)")
        if pc.passed:
            verdict, scale = LoopVerdict.CERTIFIED, c
            cert = _Cert(1.0, rng.out, tau, nu, tau_p, P, pc)
        else:  # cannot happen in exact arithmetic (the derived matrices are bounded by the checked ones)
            verdict, scale, cert = LoopVerdict.UNDECIDED, None, None
            reason = DERIVED_FAILED
    elif cert1 is not None:  # holds in the modal coordinates only
        verdict, cert, decisive, scale = LoopVerdict.UNDECIDED, None, out1, None
        checks += _spr_checks(data, out1, "") + _lyap_checks(out1, "") + [plant_check_row(cert1.plant, "c = 1")]
        reason = modal_only_reason(cert1.plant)
    else:
        verdict, cert, decisive = LoopVerdict.NOT_CERTIFIED, None, out1
        scale = rng.scale if rng is not None else None
        checks += _spr_checks(data, out1, "") + _lyap_checks(out1, "")
        reason = out1.reason
    if gain_range or verdict == LoopVerdict.CERTIFIED:
        checks.append(range_check(scale, rng is not None, verdict, gain_range, REL,
                                  f"the gain-mode loop limits c < {cap:.6g}"))
    bands, tau, nu_hat, storage, P = (), decisive.grid.tau, decisive.grid.nu_hat, None, None
    dec = decisive.spr
    if cert is not None:
        P, tau, nu_hat = cert.P, cert.tau, cert.nu * w0
        storage = Storage("continuous", cert.P, data.ss.C, k_h, cert.nu)
    if dec is not None and decisive.spr_ok:  # the published multipliers at K (for a derived one He Z only grows)
        om = np.logspace(np.log10(np.min(np.abs(data.poles_hat))) - 2, 2, 400)
        bands = band_carriers(data, k_h, tau, nu_hat, om)
    nu = nu_hat / w0
    shown = cert if cert is not None else cert1
    at = None if dec is None else (float(dec.at_omega_hat * w0) if np.isfinite(dec.at_omega_hat) else float("inf"))
    return LoopCertificate(
        plant.name, verdict, "continuous", tuple(map(float, k_h)), tuple(map(float, tau)), tuple(map(float, nu)),
        None if dec is None else dec.margin, at, scale, cap, tuple(checks),
        None if shown is None else shown.plant.P_min_eig, None if shown is None else shown.plant.decrease_max_eig,
        reason, THEOREM["continuous"], P, bands,
        {"tau": list(map(float, tau)), "nu_s": list(map(float, nu)),
         "tau_positivity": [] if shown is None else list(map(float, shown.tau_p))},
        notes=tuple(notes), storage=storage, plant_check=None if shown is None else shown.plant,
        gain_scales_checked=tuple(checked))
