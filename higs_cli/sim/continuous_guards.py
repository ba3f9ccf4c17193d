"""Mode logic and guard location for the continuous-time HIGS engine (docs/theory.md §7).

Guards are linear forms of the augmented vector ``v`` (see :mod:`continuous_model`), signed so
that an event happens when a guard falls to its level from above:

- integrator mode: ``h = s (k e - x_h)`` with ``s`` the sign of ``e`` on the arc (only the
  ``u = k e`` boundary can be left from integrator mode);
- gain mode, split in two: ``g1 = s e`` (zero crossing: back to integrator mode with x_h = 0) and
  ``g2 = s (omega e - k de/dt)`` (tangential exit: ``omega e^2 > k e de/dt`` stops holding).

A guard that starts at (or within round-off of) zero is *unarmed*: it only fires when it falls
below ``-tol`` (round-off scale), so a guard that grazes zero at an arc start never produces a
chain of zero-length arcs (numerical Zeno). Exception: a gain-mode zero-crossing guard is armed
whenever :func:`settle` did not classify e as zero (the crossing ahead is real). Signs at zero
crossings come from a look-ahead on the exact arc, never from the round-off value of ``e`` at the
event.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from higs_cli.sim.continuous_model import LoopModel, ModeData, powers, taylor
from higs_cli.sim.sampled import project
from higs_cli.sim.trajectory import MODE_GAIN, MODE_INTEGRATOR

REL_TOL = 1e-12          # round-off scale of a guard, relative to ||row||_1 ||v||_inf
THETA = np.linspace(0.0, 1.0, 9)[1:-1]
_H00 = 2 * THETA ** 3 - 3 * THETA ** 2 + 1
_H10 = THETA ** 3 - 2 * THETA ** 2 + THETA
_H01 = -2 * THETA ** 3 + 3 * THETA ** 2
_H11 = THETA ** 3 - THETA ** 2


@dataclass
class Guards:
    """The guards of one arc."""

    rows: np.ndarray       # (ng, nv)
    drows: np.ndarray      # (ng, nv) time derivatives
    level: np.ndarray      # (ng,)
    tau_min: np.ndarray    # (ng,) guard inactive before this time after the arc start (dwell)
    elem: np.ndarray       # (ng,) element index
    kind: tuple[str, ...]  # "sector" | "zero" | "tangent"


def _tols(R: np.ndarray, v: np.ndarray, md: ModeData) -> np.ndarray:
    """Round-off scale of ``R @ v`` for each row of R.

    Norm-based per block (x, x_h, xi): round-off in one plant state spreads to the others along
    the arc, but the blocks have unrelated scales (HIGS gains, exosystem derivatives)."""
    vmax = np.maximum.reduceat(np.abs(v), md.block_starts)
    return REL_TOL * ((np.abs(R) @ md.bmat) @ vmax) + 1e-300


def _tol(row: np.ndarray, v: np.ndarray, md: ModeData) -> float:
    return float(_tols(row[None, :], v, md)[0])


LOOK_AHEAD = 1e-6       # look-ahead horizon, in fine sub-steps


def look_ahead_sign(md: ModeData, v: np.ndarray, j: int, hf: float) -> float:
    """Sign of e_j just after now on the exact arc.

    Evaluated at a small look-ahead time (not from the round-off value at the event); if e is
    still at round-off level there (a double zero), the first significant Taylor term decides.
    """
    la = 10 * LOOK_AHEAD * hf
    K = taylor(md.M, v, hf, md.norm1)
    c = K @ md.E[j]                      # Taylor coefficients of e_j
    val = float(np.polynomial.polynomial.polyval(la, c))
    if abs(val) > 1e2 * _tol(md.E[j], v, md):
        return 1.0 if val > 0 else -1.0
    scale = np.array([_tol(md.E[j], Ki, md) for Ki in K]) / REL_TOL   # their round-off scale
    for i in range(c.size):
        if abs(c[i]) > 1e3 * REL_TOL * scale[i] and abs(c[i]) * hf ** i > 1e-300:
            return 1.0 if c[i] > 0 else -1.0
    return 1.0


def at_zero(e: float, de: float, tol_e: float, hf: float) -> bool:
    """e is zero for the mode logic: within round-off, or crossing within the look-ahead horizon."""
    return abs(e) <= tol_e + abs(de) * LOOK_AHEAD * hf


def settle(model: LoopModel, t: float, v: np.ndarray, modes: list[int], fired: tuple[int, str] | None,
           dwell_until: np.ndarray, dwell: float, hf: float) -> tuple[list[int], np.ndarray]:
    """Decide every element's mode at time t (after an event, a breakpoint or the start).

    Applies the fired event (zero crossing -> integrator with x_h = 0; tangential exit ->
    integrator, minimum dwell; sector hit -> project x_h = k e and re-check), projects x_h onto
    the sector, and iterates the entry/exit tests until no mode changes (the cascade's e_2 rate
    depends on H1's mode). Returns the new modes and state (x_h adjusted).
    """
    n, k, om = model.n, model.k, model.om
    v = v.copy()
    if fired is not None:
        j, kind = fired
        md = model.mode(tuple(modes))
        if kind == "zero":
            modes[j] = MODE_INTEGRATOR
            v[n + j] = 0.0
        elif kind == "tangent":
            modes[j] = MODE_INTEGRATOR
            v[n + j] = k[j] * float(md.E[j] @ v)
            dwell_until[j] = t + dwell
        else:  # sector hit or end of dwell below the boundary: project, then re-check below
            v[n + j] = k[j] * float(md.E[j] @ v)
    for _ in range(4 * max(1, model.nh)):
        md = model.mode(tuple(modes))
        changed = False
        for j in range(model.nh):
            e = float(md.E[j] @ v)
            de = float(md.dE[j] @ v)
            tol_e = _tol(md.E[j], v, md)
            g2row = om[j] * md.E[j] - k[j] * md.dE[j]
            tol_g2 = 10 * _tol(g2row, v, md)
            zero = at_zero(e, de, tol_e, hf)
            if modes[j] == MODE_GAIN:
                if zero:
                    modes[j] = MODE_INTEGRATOR
                    v[n + j] = 0.0
                    changed = True
                elif np.sign(e) * (om[j] * e - k[j] * de) <= tol_g2:
                    modes[j] = MODE_INTEGRATOR
                    v[n + j] = k[j] * e
                    dwell_until[j] = t + dwell
                    changed = True
                else:
                    v[n + j] = k[j] * e
            else:
                ke = k[j] * e
                xh = project(v[n + j], ke)   # onto the sector: the projection of the sampled step
                v[n + j] = xh
                on_boundary = abs(ke - xh) <= k[j] * tol_e + _tol(md.R[j], v, md)
                if (on_boundary and not zero and t >= dwell_until[j]
                        and np.sign(e) * (om[j] * e - k[j] * de) > tol_g2):
                    modes[j] = MODE_GAIN
                    v[n + j] = ke
                    changed = True
        if not changed:
            break
    return modes, v


def make_guards(model: LoopModel, md: ModeData, modes: list[int], v: np.ndarray, t: float,
                dwell_until: np.ndarray, hf: float) -> Guards:
    """Signed guard rows, levels (armed 0 / unarmed below the start) and dwell offsets for one arc."""
    n, k, om = model.n, model.k, model.om
    rows, elem, kind, tmin, armed = [], [], [], [], []
    for j in range(model.nh):
        if modes[j] == MODE_INTEGRATOR:
            xh = v[n + j]
            e, de = float(md.E[j] @ v), float(md.dE[j] @ v)
            if abs(xh) > 1e2 * _tol(md.R[j], v, md) and not at_zero(e, de, _tol(md.E[j], v, md), hf):
                s = 1.0 if xh > 0 else -1.0
            else:
                s = look_ahead_sign(md, v, j, hf)
            unit = np.zeros(model.nv)
            unit[n + j] = 1.0
            rows.append(s * (k[j] * md.E[j] - unit))
            kind.append("sector")
            tmin.append(max(0.0, dwell_until[j] - t))
            elem.append(j)
        else:
            e, de = float(md.E[j] @ v), float(md.dE[j] @ v)
            s = 1.0 if e > 0 else -1.0
            rows.append(s * md.E[j])
            kind.append("zero")
            tmin.append(0.0)
            elem.append(j)
            # settle() keeps an element in gain mode only if e is not at zero (at_zero): then the
            # zero crossing is a real event ahead and must fire at e = 0, even when |e| is below
            # the 10x arming margin (a tiny decoupled channel re-armed by another element's event
            # would otherwise stay in gain mode past e = 0 with the wrong sign s)
            if not at_zero(e, de, _tol(md.E[j], v, md), hf):
                armed.append(len(rows) - 1)
            rows.append(s * (om[j] * md.E[j] - k[j] * md.dE[j]))
            kind.append("tangent")
            tmin.append(0.0)
            elem.append(j)
    R = np.array(rows).reshape(len(rows), model.nv)
    g0 = R @ v
    tol = _tols(R, v, md) * 10
    # armed guards fire at 0; a guard starting at (or, after a look-ahead decision, just below)
    # zero fires only if it falls clearly below where it started
    level = np.where(g0 > tol, 0.0, np.minimum(g0, 0.0) - tol)
    level[armed] = 0.0
    return Guards(R, R @ md.M, level, np.array(tmin), np.array(elem, int), tuple(kind))


def candidates(G: np.ndarray, dG: np.ndarray, dt: np.ndarray | float, level: np.ndarray,
               margin: float) -> np.ndarray:
    """Interval indices (between consecutive samples) where a guard may reach its level.

    ``G``/``dG`` are guard values/derivatives at samples (ns, ng). An interval is a candidate if
    the guard ends at or below its level, or if its cubic Hermite interpolant comes within a
    margin of the level (a dip between samples). Returns a bool array (ns - 1,).
    """
    p0, p1 = G[:-1] - level, G[1:] - level
    dt = np.asarray(dt, float).reshape(-1, 1) if np.ndim(dt) else dt
    m0, m1 = dG[:-1] * dt, dG[1:] * dt
    cross = p1 <= 0
    herm = (_H00[None, None, :] * p0[..., None] + _H10[None, None, :] * m0[..., None]
            + _H01[None, None, :] * p1[..., None] + _H11[None, None, :] * m1[..., None]).min(axis=-1)
    dip = (m0 < 0) & (m1 > 0) & (herm <= margin * (np.abs(p0) + np.abs(p1) + np.abs(m0) + np.abs(m1)))
    return np.any(cross | dip, axis=1)


def first_root(md: ModeData, gd: Guards, v_a: np.ndarray, a: float, b: float) -> tuple[float, int] | None:
    """Earliest guard event in [a, b] (times relative to the arc start; ``v_a`` is the state at a).

    Works on the exact arc: the Taylor series of ``exp(M tau) v_a`` (converged to round-off on
    this short interval), sampled densely, bracketed, and refined with brentq.
    """
    L = b - a
    if L <= 0:
        return None
    K = taylor(md.M, v_a, L, md.norm1)
    P = K @ gd.rows.T                      # (nt, ng) polynomial coefficients of each guard
    taus = np.linspace(0.0, L, 65)
    vals = powers(taus, K.shape[0]) @ P    # (65, ng)
    best: tuple[float, int] | None = None
    for i in range(gd.rows.shape[0]):
        lo = max(0.0, gd.tau_min[i] - a)
        if lo > L:
            continue
        lev = gd.level[i]
        g = vals[:, i]
        if lo > 0:
            glo = float(powers(lo, K.shape[0])[0] @ P[:, i])
            if glo <= lev:
                cand = (a + lo, i)
                best = cand if best is None or cand[0] < best[0] else best
                continue
        idx = np.nonzero((g <= lev) & (taus > lo))[0]
        if idx.size == 0:
            continue
        i1 = int(idx[0])
        t0 = max(lo, taus[i1 - 1]) if i1 > 0 else lo
        c = P[:, i]

        def f(tau, c=c, lev=lev):
            return float(np.polynomial.polynomial.polyval(tau, c)) - lev

        if f(t0) <= 0:
            root = t0
        else:
            root = brentq(f, t0, taus[i1], xtol=1e-16 * max(L, 1e-300) + 1e-300, rtol=4 * np.finfo(float).eps)
        cand = (a + root, i)
        if best is None or cand[0] < best[0]:
            best = cand
    return best


def advance_taylor(md: ModeData, v: np.ndarray, tau: float) -> np.ndarray:
    """``exp(M tau) v`` for a short tau (Taylor series to round-off)."""
    if tau <= 0:
        return v.copy()
    K = taylor(md.M, v, tau, md.norm1)
    return powers(tau, K.shape[0])[0] @ K
