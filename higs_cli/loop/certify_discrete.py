"""Assemble the sampled-loop certificate (with its gain range and the saturation statement)."""

from __future__ import annotations

import numpy as np

from higs_cli.loop import discrete as dsc
from higs_cli.loop.problem import LoopData, gain_mode_limit, largest_scale
from higs_cli.loop.result import THEOREM, LoopCertificate
from higs_cli.loop.storage import Storage
from higs_cli.ni.result import Check
from higs_cli.plant import Implementation, Plant
from higs_cli.verdicts import LoopVerdict

REL = 5e-3


def discrete_certificate(plant: Plant, data: LoopData, k_h: np.ndarray, imp: Implementation,
                         gain_range: bool) -> LoopCertificate:
    from higs_cli.sim.discrete import output_limits

    fs, d = float(imp.sample_rate_hz), imp.delay
    sl = dsc.sampled_loop(data, fs, d)
    sol = dsc.solve(sl, k_h)
    ok = sol.check.passed
    c = sol.check
    rho = float(np.max(np.abs(np.linalg.eigvals(sl.Ad))))
    checks = [Check("sampled plant Ad stable (|eig| < 1)", rho < 1, rho, f"exact ZOH at {fs:.6g} Hz, delay {d} sample(s)"),
              Check("decrease LMI (float64 eigenvalues)", c.decrease_max_eig < -c.tol_decrease, c.decrease_max_eig,
                    f"W(z_k+1) - W(z_k) + S-procedure terms, must be < -{c.tol_decrease:.2g}; relative "
                    f"{c.decrease_rel:.3g}; solver status {sol.status} (not trusted)"),
              Check("positivity LMI (float64 eigenvalues)", c.positivity_min_eig > c.tol_positivity,
                    c.positivity_min_eig, f"must be > {c.tol_positivity:.2g}; relative {c.positivity_rel:.3g}"),
              Check("P > 0", c.P_min_eig > 0, c.P_min_eig, "scaled coordinates (||P|| <= 1)")]
    cap = gain_mode_limit(data, k_h)
    scale = None
    if gain_range:
        def test(s: float) -> bool:
            return ok if s == 1.0 else dsc.solve(sl, s * k_h).check.passed

        scale = largest_scale(test, 4.0 * max(cap, 1.0) if np.isfinite(cap) else 1e3, REL) or None
        checks.append(Check("certified gain range along K_h", scale is not None and scale >= 1.0, scale,
                            f"largest c with c K_h certified for this sampled loop (bisection, rel. {REL:g}); "
                            f"the continuous gain-mode loop limits c < {cap:.6g}"))
    limit = output_limits(imp, data.m, "implementation")
    P = dsc.P_original(data, sl, sol.P_hat) if ok else None
    sat = dsc.saturation_statement(limit) if ok else ""
    reason = "" if ok else ("no certificate: the decrease and positivity LMIs do not clear their round-off level "
                            f"(decrease max eig {c.decrease_max_eig:.3g}, positivity min eig {c.positivity_min_eig:.3g})")
    storage = Storage("discrete", P, data.ss.C, k_h, np.zeros(data.m), d, tuple(map(float, limit))) if ok else None
    return LoopCertificate(
        plant.name, LoopVerdict.CERTIFIED if ok else LoopVerdict.NOT_CERTIFIED, "discrete", tuple(map(float, k_h)),
        tuple(map(float, sol.b)), tuple(map(float, sol.c)), None, None, scale, cap, tuple(checks),
        c.P_min_eig, c.decrease_max_eig, reason, THEOREM["discrete"], P, (),
        {"tau_sector_k": sol.a.tolist(), "tau_sector_k1": sol.b.tolist(), "nu_dissipation": sol.c.tolist(),
         "tau_positivity": sol.a_pos.tolist()},
        sample_rate_hz=fs, delay_samples=d, saturation=sat, storage=storage)
