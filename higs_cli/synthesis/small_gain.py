"""Mixed NI / small-gain heuristic on certify's violation bands (docs/theory.md §3).

Where the plant is not NI (a violation band of ``higs certify``) the NI argument says nothing.
The mixed NI/small-gain theorems for *linear* loops (Patra & Lanzon 2011; Das, Pota & Petersen
2014) ask instead for a loop gain below one there. The HIGS sector bound limits its gain to
k_max (max k_i for a (multi-)HIGS, k1 k2 for a cascade), so the natural check is
k_max sup_{w in band} sigma_max(G(jw)) < 1. It is a heuristic for the hybrid loop, not a proof.

Functional core: plain functions and a frozen dataclass, no printing, no files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np

from higs_cli.plant import Plant, StateSpace

NOTE = ("heuristic: k_h sup sigma_max(G) < 1 on every violation band (mixed NI/small-gain argument for "
        "linear loops; not a proof for the hybrid loop)")
POINTS_PER_DECADE = 200
HI_FACTOR = 1e3          # an infinite band is gridded up to HI_FACTOR x the largest pole magnitude
REFINE_TOP = 5           # grid maxima refined by a bounded scalar search


@dataclass(frozen=True)
class SmallGainBand:
    """The small-gain check on one violation band.

    ``hi_rad_s = None``: the band extends to infinity. ``at_rad_s`` is where the sup was found
    (None: the w -> inf limit sigma_max(D)). ``loop_gain = k_max * sup_sigma``. ``source`` is
    "model" (state space, grid + refinement) or "frd" (only the measured points inside the band:
    the sup between them is not known). NaN values mean the band holds no data.
    """

    lo_rad_s: float
    hi_rad_s: float | None
    sup_sigma: float
    at_rad_s: float | None
    loop_gain: float
    below_one: bool
    source: str = "model"

    def to_dict(self) -> dict[str, Any]:
        return {"lo_rad_s": self.lo_rad_s, "hi_rad_s": self.hi_rad_s, "sup_sigma": self.sup_sigma,
                "at_rad_s": self.at_rad_s, "loop_gain": self.loop_gain, "below_one": bool(self.below_one),
                "source": self.source}


def higs_gain_bound(ctrl_type: str, k_h: Sequence[float]) -> float:
    """Bound on the HIGS's 2-norm gain from its sector: max k_i, or k1 k2 for a cascade."""
    k = [float(v) for v in k_h]
    return k[0] * k[1] if ctrl_type == "cascade_higs" else max(k)


def _sigma_max(G: np.ndarray) -> np.ndarray:
    return np.linalg.svd(G, compute_uv=False)[..., 0]


def sup_sigma_model(ss: StateSpace, lo: float, hi: float | None,
                    points_per_decade: int = POINTS_PER_DECADE) -> tuple[float, float | None]:
    """sup of sigma_max(G(jw)) over [lo, hi] (hi None: [lo, inf)) and where it is attained.

    Log grid over the band plus its ends, the plant's pole magnitudes inside it (lightly damped
    peaks are narrower than any affordable grid), a bounded refinement in log w around the best
    grid points, and for an infinite band the limit sigma_max(D).
    """
    from scipy.optimize import minimize_scalar

    from higs_cli.lti import freqresp

    poles = np.abs(np.linalg.eigvals(ss.A)) if ss.n_states else np.zeros(0)
    top = float(np.max(poles, initial=0.0))
    hi_eff = hi if hi is not None else HI_FACTOR * max(top, lo, 1.0)
    pos = poles[poles > 0]
    # lowest gridded frequency of a band starting at DC: far below every pole and the band end
    lo_log = lo if lo > 0 else 1e-6 * min(float(np.min(pos, initial=hi_eff)), hi_eff)
    lo_log = min(lo_log, hi_eff)
    n = max(2, int(math.ceil(points_per_decade * math.log10(max(hi_eff / lo_log, 1.0 + 1e-12)))) + 1)
    w = np.concatenate([np.geomspace(lo_log, hi_eff, n), [lo, hi_eff], poles[(poles >= lo) & (poles <= hi_eff)]])
    w = np.unique(w)
    s = _sigma_max(freqresp(ss, w))
    best = int(np.argmax(s))
    sup, at = float(s[best]), float(w[best])

    def neg(x: float) -> float:
        return -float(_sigma_max(freqresp(ss, np.array([math.exp(x)])))[0])

    # refine around the largest local maxima of the grid (interior and ends)
    interior = np.flatnonzero((s >= np.roll(s, 1)) & (s >= np.roll(s, -1)))
    cand = np.unique(np.concatenate([interior, [0, s.size - 1, best]]))
    cand = cand[np.argsort(-s[cand])][:REFINE_TOP]
    for i in cand:
        a, b = w[max(i - 1, 0)], w[min(i + 1, s.size - 1)]
        if a <= 0:
            a = min(lo_log, b)
        if not b > a:
            continue
        r = minimize_scalar(neg, bounds=(math.log(a), math.log(b)), method="bounded",
                            options={"xatol": 1e-10})
        if -r.fun > sup:
            sup, at = float(-r.fun), float(math.exp(r.x))
    if hi is None:
        sd = float(_sigma_max(ss.D[None])[0]) if ss.D.size else 0.0
        if sd > sup:
            sup, at = sd, None
    return sup, at


def sup_sigma_frd(omega: np.ndarray, response: np.ndarray, lo: float,
                  hi: float | None) -> tuple[float, float | None]:
    """Largest sigma_max over the measured points inside [lo, hi] (NaN, None if there are none)."""
    omega = np.asarray(omega, float)
    inside = (omega >= lo) & (omega <= (math.inf if hi is None else hi))
    if not np.any(inside):
        return math.nan, None
    s = _sigma_max(np.asarray(response)[inside])
    i = int(np.argmax(s))
    return float(s[i]), float(omega[inside][i])


def small_gain_bands(plant: Plant, bands: Iterable[Any], k_max: float) -> tuple[SmallGainBand, ...]:
    """The small-gain check on each violation band (objects with ``lo_rad_s``, ``hi_rad_s``).

    G from the state-space model when there is one, else from the FRD points inside the band.
    """
    out = []
    for b in bands:
        # an edge decided by round-off (None, edge_limited_by_roundoff) is taken at its outer bound
        lo = float(b.lo_outer) if hasattr(b, "lo_outer") else float(b.lo_rad_s)
        hi = b.hi_outer if hasattr(b, "hi_outer") else b.hi_rad_s
        hi = None if hi is None else float(hi)
        if plant.ss is not None:
            sup, at = sup_sigma_model(plant.ss, lo, hi)
            source = "model"
        elif plant.frd is not None:
            sup, at = sup_sigma_frd(plant.frd.omega_rad_s, plant.frd.response, lo, hi)
            source = "frd"
        else:
            continue
        gain = float(k_max) * sup
        out.append(SmallGainBand(lo, hi, sup, at, gain, bool(gain < 1.0), source))
    return tuple(out)


def describe(band: SmallGainBand) -> str:
    """One line for the terminal and the report."""
    hi = "inf" if band.hi_rad_s is None else f"{band.hi_rad_s:.7g}"  # band edges: 7 digits, as certify prints them
    if not math.isfinite(band.sup_sigma):
        return f"band {band.lo_rad_s:.7g}..{hi} rad/s: no {band.source} data inside the band, not checked"
    at = "w -> inf (sigma_max(D))" if band.at_rad_s is None else f"{band.at_rad_s:.5g} rad/s"
    tag = "< 1" if band.below_one else ">= 1 (heuristic fails)"
    src = " (FRD points inside the band only)" if band.source == "frd" else ""
    return (f"band {band.lo_rad_s:.7g}..{hi} rad/s: k_max sup sigma_max(G) = {band.loop_gain:.4g} {tag}; "
            f"sup sigma_max = {band.sup_sigma:.4g} at {at}{src}")
