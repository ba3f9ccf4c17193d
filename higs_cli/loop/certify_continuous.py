"""Assemble the continuous-loop certificate (with its gain range and band carriers)."""

from __future__ import annotations

import numpy as np

from higs_cli.loop.continuous import band_carriers, certify_continuous, multipliers_spr
from higs_cli.loop.problem import LoopData, gain_mode_abscissa, gain_mode_limit, largest_scale
from higs_cli.loop.result import THEOREM, LoopCertificate
from higs_cli.loop.storage import Storage
from higs_cli.ni.result import Check
from higs_cli.plant import Plant
from higs_cli.verdicts import LoopVerdict

REL = 1e-3


def _gain_range(data: LoopData, k_h: np.ndarray, cap: float, certified_at_1: bool) -> float | None:
    if not data.hurwitz or cap <= 0:
        return None
    c = largest_scale(lambda s: s == 1.0 and certified_at_1 or multipliers_spr(data, s * k_h, scan=False).spr_ok, cap, REL)
    for _ in range(4):  # the bisection used the frequency test; the scale is certified only with its P
        if c <= 0:
            return None
        if certify_continuous(data, c * k_h).certified:
            return float(c)
        c *= 1 - REL
    return None


def continuous_certificate(plant: Plant, data: LoopData, k_h: np.ndarray, gain_range: bool) -> LoopCertificate:
    out = certify_continuous(data, k_h)
    cap = gain_mode_limit(data, k_h)
    w0 = data.w0
    checks = [Check("A Hurwitz", data.hurwitz, data.spectral_abscissa_rad_s, "spectral abscissa, rad/s"),
              Check("gain-mode loop A + B K C Hurwitz (necessary)", cap > 1.0,
                    gain_mode_abscissa(data, k_h),
                    f"spectral abscissa, rad/s; stays Hurwitz for scales of K_h below {cap:.6g}")]
    g, dec, ly = out.grid, out.spr, out.lyap
    if g.grid_points:
        checks.append(Check("grid multipliers (" + ("LP" if data.m == 1 else "SDP") + ")", g.t_grid > 0, g.t_grid,
                            f"min lambda_min He Z on {g.grid_points} frequencies, 0 and inf; {out.rounds} round(s) "
                            f"of cutting planes; solver status {g.status} (not trusted)"))
    if dec is not None:
        checks += [Check("He Z(0) > 0", dec.at_zero > dec.tol, dec.at_zero, "He(T - T K G(0))"),
                   Check("He Z(inf) > 0", dec.at_inf > dec.tol, dec.at_inf, "He(T + N C B)"),
                   Check("exact SPR test of Z = T - TKG + sNG", dec.spr, dec.margin,
                         f"{len(dec.candidates)} Hamiltonian candidate(s) sign-checked, {len(dec.violations)} "
                         f"violation band(s), {dec.evaluations} evaluations; round-off level {dec.tol:.2g}"
                         + (f"; {dec.reason}" if dec.reason else ""))]
    if ly is not None:
        s, o = ly.scaled, ly.original
        checks += [Check("decrease LMI (float64 eigenvalues)", s.decrease_max_eig < -s.tol_decrease, s.decrease_max_eig,
                         f"scaled coordinates, must be < -{s.tol_decrease:.2g}; relative {s.decrease_rel:.3g}; "
                         f"original coordinates {o.decrease_max_eig:.3g} (relative {o.decrease_rel:.3g})"),
                   Check("positivity LMI (float64 eigenvalues)", s.positivity_min_eig > s.tol_positivity,
                         s.positivity_min_eig, f"must be > {s.tol_positivity:.2g}; relative {s.positivity_rel:.3g}; "
                         f"original coordinates {o.positivity_min_eig:.3g}"),
                   Check("P > 0", o.P_min_eig > 0, o.P_min_eig, "original coordinates")]
    scale = _gain_range(data, k_h, cap, out.certified) if gain_range else None
    if gain_range:
        checks.append(Check("certified gain range along K_h", scale is not None and scale >= 1.0, scale,
                             f"largest c with c K_h certified (bisection, rel. {REL:g}); the gain-mode loop "
                             f"limits c < {cap:.6g}"))
    verdict = LoopVerdict.CERTIFIED if out.certified else LoopVerdict.NOT_CERTIFIED
    reason = out.reason if not out.certified else ""
    bands, P, tau, nu, storage = (), None, tuple(g.tau), tuple(g.nu_hat / w0), None
    if dec is not None and out.spr_ok:
        om = np.logspace(np.log10(np.min(np.abs(data.poles_hat))) - 2, 2, 400)
        bands = band_carriers(data, k_h, g.tau, g.nu_hat, om)
    if out.certified and ly is not None:
        P, nu = ly.P, tuple(ly.nu)
        storage = Storage("continuous", ly.P, data.ss.C, k_h, ly.nu)
    at = None if dec is None else (float(dec.at_omega_hat * w0) if np.isfinite(dec.at_omega_hat) else float("inf"))
    return LoopCertificate(
        plant.name, verdict, "continuous", tuple(map(float, k_h)), tuple(map(float, tau)), tuple(map(float, nu)),
        None if dec is None else dec.margin, at, scale, cap, tuple(checks),
        None if ly is None else ly.original.P_min_eig, None if ly is None else ly.scaled.decrease_max_eig,
        reason, THEOREM["continuous"], P, bands,
        {"tau": list(map(float, tau)), "nu_s": list(map(float, nu)),
         "tau_positivity": [] if ly is None else list(map(float, ly.tau_p / w0))},
        storage=storage)
