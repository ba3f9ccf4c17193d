"""Model/data misfit and the bands where the data themselves are not NI."""

from __future__ import annotations

from typing import Any

import numpy as np

from higs_cli.ni.result import true_runs

NOISE_FACTOR = 2.0  # a smoothed-data violation counts when lambda_min < -NOISE_FACTOR * noise * ||G||


def _stats(x: np.ndarray) -> dict[str, float]:
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"median_rel": float("nan"), "max_rel": float("nan")}
    return {"median_rel": float(np.median(x)), "max_rel": float(np.max(x))}


def point_misfit(G_model: np.ndarray, G_data: np.ndarray) -> np.ndarray:
    """``||G_model - G_data||_F / ||G_data||_F`` per frequency point (all channels together)."""
    return np.linalg.norm(G_model - G_data, axis=(1, 2)) / np.maximum(np.linalg.norm(G_data, axis=(1, 2)), 1e-300)


def misfit_summary(omega: np.ndarray, G_data: np.ndarray, G_model: np.ndarray, mask: np.ndarray) -> dict[str, Any]:
    """Relative misfit over the fitted points: overall, per channel (``G11``...) and per decade."""
    Gd, Gm, w = G_data[mask], G_model[mask], omega[mask]
    out: dict[str, Any] = dict(_stats(point_misfit(Gm, Gd)))
    out["definition"] = ("per point ||G_model - G_data||_F / ||G_data||_F over all channels; per channel "
                         "|G_model_ij - G_data_ij| / |G_data_ij|")
    per = {}
    for i in range(Gd.shape[1]):
        for j in range(Gd.shape[2]):
            e = np.abs(Gm[:, i, j] - Gd[:, i, j]) / np.maximum(np.abs(Gd[:, i, j]), 1e-300)
            per[f"G{i + 1}{j + 1}" if max(Gd.shape[1:]) < 10 else f"G{i + 1}_{j + 1}"] = _stats(e)
    out["per_channel"] = per
    bands = []
    edges = 10.0 ** np.arange(np.floor(np.log10(w[0])), np.ceil(np.log10(w[-1])) + 1)
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (w >= lo) & (w < hi)
        if sel.any():
            bands.append({"lo_rad_s": float(max(lo, w[0])), "hi_rad_s": float(min(hi, w[-1])),
                          "points": int(sel.sum()), **_stats(point_misfit(Gm[sel], Gd[sel]))})
    out["per_band"] = bands
    return out


def _lam(G: np.ndarray) -> np.ndarray:
    Hm = 1j * (G - np.conj(np.swapaxes(G, 1, 2)))
    return np.linalg.eigvalsh(0.5 * (Hm + np.conj(np.swapaxes(Hm, 1, 2))))[:, 0]


def not_ni_bands(omega: np.ndarray, G_data: np.ndarray, G_smooth: np.ndarray,
                 G_ni: np.ndarray | None) -> list[dict[str, Any]]:
    """Bands where the data are not NI, judged against their noise.

    The data are smoothed by the unconstrained fit (same poles, free residues), whose relative
    misfit estimates the noise level; a point is not NI when the smoothed lambda_min of
    j(G - G^*) is below ``-NOISE_FACTOR * noise * ||G_data||_2``. Each band reports the data's
    worst lambda_min, the NI model's misfit there and the unconstrained fit's (the cost of NI).
    """
    noise = float(np.median(point_misfit(G_smooth, G_data)))
    scale = np.linalg.norm(G_data, ord=2, axis=(1, 2))
    lam_s = _lam(G_smooth)
    lam_d = _lam(G_data)
    bad = lam_s < -NOISE_FACTOR * max(noise, 1e-6) * scale  # 1e-6: round-off of the fit itself
    out = []
    for i, j in true_runs(bad):
        sel = slice(i, j + 1)
        k = i + int(np.argmin(lam_d[sel] / scale[sel]))
        e_un = point_misfit(G_smooth[sel], G_data[sel])
        e_ni = point_misfit(G_ni[sel], G_data[sel]) if G_ni is not None else np.full(1, np.nan)
        out.append({"lo_rad_s": float(omega[i]), "hi_rad_s": float(omega[j]), "points": int(j - i + 1),
                    "worst": float(lam_d[k]), "worst_rel": float(lam_d[k] / scale[k]), "at_rad_s": float(omega[k]),
                    "misfit_ni_median": float(np.median(e_ni)), "misfit_unconstrained_median": float(np.median(e_un)),
                    "noise_estimate": noise})
    return out
