"""Checks of the data before a fit: band, point count, low-frequency behaviour, peak count."""

from __future__ import annotations

import numpy as np

from higs_cli.errors import ArgumentError


def select_band(omega: np.ndarray, band: tuple[float, float] | None, src: str) -> np.ndarray:
    """Boolean mask of the points inside ``band``; the band must lie inside the measured data."""
    if band is None:
        return np.ones(omega.size, bool)
    try:
        lo, hi = (float(band[0]), float(band[1]))
    except (TypeError, ValueError, IndexError):
        raise ArgumentError("band", f"expected (lo_rad_s, hi_rad_s), got {band!r}") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
        raise ArgumentError("band", f"expected 0 < lo < hi (rad/s), got ({lo:g}, {hi:g})")
    w0, w1 = float(omega[0]), float(omega[-1])
    if lo < w0 * (1 - 1e-9) or hi > w1 * (1 + 1e-9):
        raise ArgumentError("band", f"({lo:g}, {hi:g}) rad/s is outside the measured data of {src} "
                                    f"({w0:.6g} .. {w1:.6g} rad/s)")
    return (omega >= lo * (1 - 1e-12)) & (omega <= hi * (1 + 1e-12))


def min_points(n_poles: int, rigid: bool) -> int:
    """Points a fit with ``n_poles`` common poles needs: the relaxed VF step has ``n_poles + 1``
    unknowns of sigma and ``n_poles + 1 (+1 rigid body)`` per channel, two real equations per point."""
    return n_poles + 1 + (1 if rigid else 0) + 1


def low_frequency_behaviour(omega: np.ndarray, H: np.ndarray) -> str:
    """"rigid_body" (|G| ~ 1/w^2, G real negative at the low end), "integrator" (|G| ~ 1/w,
    phase -90 deg) or "finite"."""
    k = max(3, omega.size // 20)
    if omega.size < 6:
        return "finite"
    mag = np.linalg.norm(H[:k], axis=(1, 2))
    slope = float(np.polyfit(np.log(omega[:k]), np.log(np.maximum(mag, 1e-300)), 1)[0])
    tr = np.trace(H[:k], axis1=1, axis2=2)
    if slope < -1.7 and np.all(tr.real < 0) and np.median(np.abs(tr.imag) / np.abs(tr.real)) < 0.3:
        return "rigid_body"
    if -1.3 < slope < -0.7 and np.median(np.abs(tr.real) / np.maximum(np.abs(tr.imag), 1e-300)) < 0.3:
        return "integrator"
    return "finite"


def count_peaks(omega: np.ndarray, H: np.ndarray, prominence_db: float = 3.0) -> int:
    """Resonance peaks of the largest singular value: local maxima standing ``prominence_db``
    above the lowest point between them and the next higher peak (or the band end) on each side."""
    sv = np.linalg.svd(H, compute_uv=False)[:, 0]
    db = 20 * np.log10(np.maximum(sv, 1e-300))
    n = 0
    for i in range(1, db.size - 1):
        if not (db[i] >= db[i - 1] and db[i] > db[i + 1]):
            continue
        left = db[:i][::-1]
        right = db[i + 1:]

        def drop(side: np.ndarray) -> float:
            higher = np.nonzero(side > db[i])[0]  # noqa: B023
            seg = side[:higher[0]] if higher.size else side
            return float(db[i] - seg.min()) if seg.size else 0.0  # noqa: B023

        if min(drop(left), drop(right)) >= prominence_db:
            n += 1
    return n
