"""The continuous-loop pipeline: grid multipliers -> exact SPR decision -> cutting planes -> P.

:func:`certify_continuous` never takes a solver's word: the multipliers are accepted only when
:func:`higs_cli.loop.spr.decide` shows Z SPR on the whole axis, and P only when both LMI matrices,
rebuilt in float64, clear their round-off level (:mod:`higs_cli.loop.lyapunov`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from higs_cli.loop import lyapunov
from higs_cli.loop.multipliers import SOLVED, GridMultipliers, initial_grid, search, tau_nu_shares
from higs_cli.loop.problem import LoopData
from higs_cli.loop.result import BandCarrier
from higs_cli.loop.spr import SPRDecision, decide

MAX_ROUNDS = 8


@dataclass(frozen=True)
class ContinuousOutcome:
    spr_ok: bool
    grid: GridMultipliers
    spr: SPRDecision | None
    rounds: int
    reason: str
    lyap: lyapunov.ContinuousLyapunov | None = None

    @property
    def certified(self) -> bool:
        return self.spr_ok and self.lyap is not None and self.lyap.scaled.passed


def multipliers_spr(data: LoopData, k_h: np.ndarray, omega_hat: np.ndarray | None = None, *,
                    scan: bool = True) -> ContinuousOutcome:
    """Grid search and exact decision, adding the refuted frequencies to the grid until it holds."""
    om = initial_grid(data) if omega_hat is None else omega_hat
    dec = None
    g = None
    for r in range(1, MAX_ROUNDS + 1):
        g = search(data, k_h, om)
        if g.status not in SOLVED:
            return ContinuousOutcome(False, g, dec, r, f"the multiplier search did not converge (solver status "
                                     f"{g.status}): nothing is proved either way")
        if not g.t_grid > 0:
            return ContinuousOutcome(False, g, dec, r, "no diagonal multipliers make He Z positive at the "
                                     f"{g.grid_points} grid frequencies, 0 and inf (grid optimum {g.t_grid:.3g}): "
                                     "the grid is a relaxation, so none exist")
        dec = decide(data, k_h, g.tau, g.nu_hat, scan=scan)
        if dec.spr:
            return ContinuousOutcome(True, g, dec, r, "")
        new = [dec.at_omega_hat] if 0 < dec.at_omega_hat < np.inf else []
        for lo, hi, _worst, at in dec.violations:
            new += [at, lo if lo > 0 else at * 0.5, hi if hi is not None else at * 2]
            if hi is not None and lo > 0:
                new += list(np.geomspace(lo, hi, 5))
        new = np.asarray([w for w in new if np.isfinite(w) and w > 0])
        if new.size == 0 or np.all(np.isin(new, om)):
            break
        om = np.unique(np.concatenate([om, new]))
    return ContinuousOutcome(False, g, dec, MAX_ROUNDS, "the grid multipliers were refuted by the exact test "
                             f"in every round ({dec.reason if dec else ''})")


def certify_continuous(data: LoopData, k_h: np.ndarray) -> ContinuousOutcome:
    """The full continuous certificate for K = diag(k_h)."""
    if not data.hurwitz:
        g = GridMultipliers(np.zeros(data.m), np.zeros(data.m), float("nan"), "not attempted", 0)
        return ContinuousOutcome(False, g, None, 0, "A is not Hurwitz (spectral abscissa "
                                 f"{data.spectral_abscissa_rad_s:.3g} rad/s): with u = 0 the decrease LMI needs "
                                 "PA + A'P < 0 and P > 0, so no strict certificate exists")
    out = multipliers_spr(data, k_h)
    if not out.spr_ok:
        return out
    ly = lyapunov.solve(data, k_h, out.grid.tau, out.grid.nu_hat)
    reason = "" if ly.scaled.passed else ("the Lyapunov LMIs do not clear their round-off level "
                                         f"(decrease max eig {ly.scaled.decrease_max_eig:.3g}, "
                                         f"positivity min eig {ly.scaled.positivity_min_eig:.3g})")
    return ContinuousOutcome(True, out.grid, out.spr, out.rounds, reason, ly)


def band_carriers(data: LoopData, k_h, tau, nu_hat, omega_hat: np.ndarray) -> tuple[BandCarrier, ...]:
    """Runs of frequencies where the tau share (resp. the nu share) of He Z is the larger one."""
    G = data.G(omega_hat)
    a, b = tau_nu_shares(G, omega_hat, k_h, tau, nu_hat)
    lab = np.where(a >= b, "tau", "nu")
    out, i = [], 0
    w = omega_hat * data.w0
    while i < lab.size:
        j = i
        while j + 1 < lab.size and lab[j + 1] == lab[i]:
            j += 1
        lo = 0.0 if i == 0 else float(np.sqrt(w[i - 1] * w[i]))
        hi = float("inf") if j == lab.size - 1 else float(np.sqrt(w[j] * w[j + 1]))
        out.append(BandCarrier(lo, hi, str(lab[i]), float(a[i:j + 1].min()), float(b[i:j + 1].min())))
        i = j + 1
    return tuple(out)
