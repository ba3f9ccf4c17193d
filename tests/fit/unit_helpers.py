"""Shared helpers of the fit tests: noisy FRD of a known model."""

from __future__ import annotations

import numpy as np

from higs_cli.lti import freqresp
from higs_cli.plant import FrequencyData, StateSpace


def noisy_frd(ss: StateSpace, omega: np.ndarray, noise: float = 0.01, seed: int = 0,
              source: str = "synthetic") -> FrequencyData:
    """``G(j omega) (1 + noise * n)`` with n complex standard normal (E|n|^2 = 1) per entry."""
    G = freqresp(ss, omega)
    rng = np.random.default_rng(seed)
    n = (rng.normal(size=G.shape) + 1j * rng.normal(size=G.shape)) / np.sqrt(2)
    return FrequencyData(np.asarray(omega, float), G * (1 + noise * n), source)


def band_of(ss: StateSpace, points: int = 500, lo: float = 0.2, hi: float = 5.0) -> np.ndarray:
    wn = np.abs(np.linalg.eigvals(ss.A))
    wn = wn[wn > 1e-9]
    return np.geomspace(wn.min() * lo, wn.max() * hi, points)


def true_modes(ss: StateSpace) -> tuple[np.ndarray, np.ndarray]:
    """(natural frequencies, damping ratios) of the oscillatory poles, sorted."""
    ev = np.linalg.eigvals(ss.A)
    ev = ev[ev.imag > 0]
    wn = np.abs(ev)
    order = np.argsort(wn)
    return wn[order], (-ev.real / wn)[order]
