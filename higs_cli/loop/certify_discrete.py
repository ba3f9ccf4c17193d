"""Assemble the sampled-loop certificate (with its gain range and the saturation statement).

As for the continuous engine (:mod:`higs_cli.loop.certify_continuous`): a certificate at a scale
c >= 1 gives one at K_h (:func:`higs_cli.loop.lower_gain.discrete`), every published certificate
is re-checked in the plant's coordinates with a 50-digit ZOH (:func:`higs_cli.loop.recheck.discrete`),
and one that holds only in the modal coordinates is ``undecided``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from higs_cli.loop import discrete as dsc
from higs_cli.loop import lower_gain, recheck
from higs_cli.loop.certify_continuous import DERIVED_FAILED, modal_only_reason, plant_check_row, range_check
from higs_cli.loop.problem import LoopData, end_points, gain_mode_limit, largest_scale
from higs_cli.loop.result import THEOREM, LoopCertificate
from higs_cli.loop.storage import Storage
from higs_cli.ni.result import Check
from higs_cli.plant import Implementation, Plant
from higs_cli.verdicts import LoopVerdict

REL = 5e-3


@dataclass(frozen=True)
class _Cert:
    scale: float
    sol: dsc.DiscreteLyapunov
    mult: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # a (sector k), b (sector k+1), mu, a'
    P: np.ndarray  # z = (x, h_k, ..., h_k-d), plant coordinates
    plant: recheck.PlantCheck


def _full(data: LoopData, sl: dsc.SampledLoop, k_h: np.ndarray, scale: float, fs: float,
          sol: dsc.DiscreteLyapunov | None = None) -> tuple[dsc.DiscreteLyapunov, _Cert | None]:
    sol = sol if sol is not None else dsc.solve(sl, scale * k_h)
    if not sol.check.passed:
        return sol, None
    P = dsc.P_original(data, sl, sol.P_hat)
    mult = (sol.a, sol.b, sol.c, sol.a_pos)
    pc = recheck.discrete(data.ss, fs, sl.delay, scale * k_h, *mult, P)
    return sol, _Cert(scale, sol, mult, P, pc)


def _lyap_checks(sol: dsc.DiscreteLyapunov, label: str) -> list[Check]:
    c = sol.check
    return [Check(f"decrease LMI{label} (float64, scaled modal coordinates)", c.decrease_max_eig < -c.tol_decrease,
                  c.decrease_max_eig, f"W(z_k+1) - W(z_k) + S-procedure terms, must be < -{c.tol_decrease:.2g}; "
                  f"relative {c.decrease_rel:.3g}; solver status {sol.status} (not trusted); the search's filter, "
                  "the decision is the re-check in the plant's coordinates"),
            Check(f"positivity LMI{label} (float64, scaled modal coordinates)", c.positivity_min_eig > c.tol_positivity,
                  c.positivity_min_eig, f"must be > {c.tol_positivity:.2g}; relative {c.positivity_rel:.3g}")]


def discrete_certificate(plant: Plant, data: LoopData, k_h: np.ndarray, imp: Implementation,
                         gain_range: bool) -> LoopCertificate:
    from higs_cli.sim.discrete import output_limits

    fs, d = float(imp.sample_rate_hz), imp.delay
    sl = dsc.sampled_loop(data, fs, d)
    sol1, cert1 = _full(data, sl, k_h, 1.0, fs)
    ok1 = cert1 is not None and cert1.plant.passed
    rho = float(np.max(np.abs(np.linalg.eigvals(sl.Ad))))
    checks = [Check("sampled plant Ad stable (|eig| < 1)", rho < 1, rho, f"exact ZOH at {fs:.6g} Hz, delay {d} sample(s)")]
    cap = gain_mode_limit(data, k_h)
    checked: list[float] = [1.0]
    rng = None
    if gain_range or not ok1:
        def test(s: float) -> bool:
            return ok1 if s == 1.0 else dsc.solve(sl, s * k_h).check.passed

        c = largest_scale(test, 4.0 * max(cap, 1.0) if np.isfinite(cap) else 1e3, REL)
        for s in end_points(c, REL) if c > 0 else []:  # the end point's certificate, re-checked in plant coordinates
            checked.append(float(s))
            _s, cert = _full(data, sl, k_h, s, fs, sol1 if s == 1.0 else None)
            if cert is not None and cert.plant.passed:
                rng = cert
                break
    notes: list[str] = []
    reason = ""
    if ok1:
        verdict, cert, scale = LoopVerdict.CERTIFIED, cert1, (max(rng.scale, 1.0) if rng is not None else 1.0)
        checks += _lyap_checks(sol1, "") + [plant_check_row(cert1.plant, "c = 1")]
    elif rng is not None and rng.scale >= 1.0:
        c = rng.scale
        a, b, mu, a_p, P = lower_gain.discrete(c, k_h, data.n, *rng.mult, rng.P)
        pc = recheck.discrete(data.ss, fs, d, k_h, a, b, mu, a_p, P)
        checks += _lyap_checks(rng.sol, f" at c = {c:.6g}")
        checks += [plant_check_row(rng.plant, f"c = {c:.6g}"), plant_check_row(pc, "c = 1, derived")]
        why = "its LMIs did not clear their round-off level" if cert1 is None else \
            "its re-check in the plant's coordinates failed"
        notes.append(f"the LMI solve at c = 1 did not give a certificate ({why}); the certificate at c = 1 is derived "
                     f"from the one at c = {c:.6g} (multipliers of the sectors times c, W plus mu (1 - 1/c) h_k^2 / (2 k): "
                     "docs/loop_certificate_proof.md, section 4)")
        if pc.passed:
            verdict, scale = LoopVerdict.CERTIFIED, c
            cert = _Cert(1.0, rng.sol, (a, b, mu, a_p), P, pc)
        else:  # cannot happen in exact arithmetic (the derived matrices are bounded by the checked ones)
            verdict, scale, cert = LoopVerdict.UNDECIDED, None, None
            reason = DERIVED_FAILED
    elif cert1 is not None:
        verdict, cert, scale = LoopVerdict.UNDECIDED, None, None
        checks += _lyap_checks(sol1, "") + [plant_check_row(cert1.plant, "c = 1")]
        reason = modal_only_reason(cert1.plant)
    else:
        verdict, cert = LoopVerdict.NOT_CERTIFIED, None
        scale = rng.scale if rng is not None else None
        checks += _lyap_checks(sol1, "")
        c1 = sol1.check
        reason = ("no certificate: the decrease and positivity LMIs do not clear their round-off level "
                  f"(decrease max eig {c1.decrease_max_eig:.3g}, positivity min eig {c1.positivity_min_eig:.3g})")
    if gain_range or verdict == LoopVerdict.CERTIFIED:
        checks.append(range_check(scale, rng is not None, verdict, gain_range, REL,
                                  f"the continuous gain-mode loop limits c < {cap:.6g}"))
    limit = output_limits(imp, data.m, "implementation")
    shown = cert if cert is not None else cert1
    mult = shown.mult if shown is not None else (sol1.a, sol1.b, sol1.c, sol1.a_pos)
    sat = dsc.saturation_statement(limit) if cert is not None else ""
    storage = Storage("discrete", cert.P, data.ss.C, k_h, np.zeros(data.m), d, tuple(map(float, limit))) \
        if cert is not None else None
    return LoopCertificate(
        plant.name, verdict, "discrete", tuple(map(float, k_h)),
        tuple(map(float, mult[1])), tuple(map(float, mult[2])), None, None, scale, cap, tuple(checks),
        None if shown is None else shown.plant.P_min_eig, None if shown is None else shown.plant.decrease_max_eig,
        reason, THEOREM["discrete"], None if cert is None else cert.P, (),
        {"tau_sector_k": list(map(float, mult[0])), "tau_sector_k1": list(map(float, mult[1])),
         "nu_dissipation": list(map(float, mult[2])), "tau_positivity": list(map(float, mult[3]))},
        sample_rate_hz=fs, delay_samples=d, saturation=sat, notes=tuple(notes), storage=storage,
        plant_check=None if shown is None else shown.plant, gain_scales_checked=tuple(checked))
