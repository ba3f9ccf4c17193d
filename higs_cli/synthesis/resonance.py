"""Where to look for omega_h: each channel's first resonance, and the default grid around it."""

from __future__ import annotations

import numpy as np

from higs_cli.lti import dc_gain, freqresp
from higs_cli.plant import FrequencyData, StateSpace

# Default grid: omega_h from 0.05 to 2 times k_h * (the channel's first resonance, rad/s); the
# paper's hand-tuned MEMS design sits at 0.86 of it (omega_h = half the resonance, k_h ~ 0.58).
GRID_SPAN = (0.05, 2.0)
GRID_POINTS = 13


def first_resonance(ss: StateSpace) -> np.ndarray:
    """First resonance (rad/s) seen by each diagonal channel ``G_ii``, shape (p,).

    Candidates are the damped frequencies of the complex poles with zeta < 0.5; channel i takes
    the lowest one at which ``|G_ii|`` exceeds 1.5 times its DC value and 1/10 of its largest
    peak (a mode of this channel, not a faint coupled one). Channels
    without such a peak fall back to the lowest pole magnitude (overdamped plants).
    """
    lam = np.linalg.eigvals(ss.A)
    mag = np.abs(lam)
    osc = lam[(lam.imag > 0) & (-lam.real < 0.5 * mag)]
    fallback = float(np.min(mag[mag > 0])) if np.any(mag > 0) else 1.0
    p = min(ss.n_outputs, ss.n_inputs)
    out = np.full(p, fallback)
    if osc.size == 0:
        return out
    cand = np.sort(np.abs(osc.imag))
    try:
        G = freqresp(ss, cand)
    except np.linalg.LinAlgError:  # a lossless mode: G is infinite exactly at its pole, look just beside it
        G = freqresp(ss, cand * (1 + 1e-6))
    try:
        dc = np.abs(dc_gain(ss))
    except np.linalg.LinAlgError:
        dc = np.zeros((ss.n_outputs, ss.n_inputs))
    for i in range(p):
        a = np.abs(G[:, i, i])
        peaks = (a > 1.5 * dc[i, i]) & (a >= 0.1 * np.max(a))   # visible and not a spill-over mode
        if np.any(peaks):
            out[i] = float(cand[np.argmax(peaks)])
        else:
            out[i] = float(cand[0])
    return out


def first_resonance_frd(frd: FrequencyData) -> np.ndarray:
    """First resonance per channel from measured data: the first local maximum of ``|G_ii|``
    that exceeds 1.5 times the lowest-frequency magnitude, else the largest peak."""
    w = frd.omega_rad_s
    p = min(frd.shape)
    out = np.empty(p)
    for i in range(p):
        a = np.abs(frd.response[:, i, i])
        loc = np.flatnonzero((a[1:-1] >= a[:-2]) & (a[1:-1] >= a[2:]) & (a[1:-1] > 1.5 * a[0])) + 1
        out[i] = float(w[loc[0]] if loc.size else w[int(np.argmax(a))])
    return out


def default_grid(center: np.ndarray, points: int = GRID_POINTS,
                 span: tuple[float, float] = GRID_SPAN) -> list[np.ndarray]:
    """Log-spaced omega_h values per channel from ``span[0]`` to ``span[1]`` times ``center``
    (``k_h`` times the first resonance: omega_h acts through omega_h / (k_h omega))."""
    rel = np.geomspace(span[0], span[1], points)
    return [float(w) * rel for w in np.atleast_1d(center)]
