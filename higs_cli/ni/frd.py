"""NI analysis of measured frequency-response data: over the measured band only.

Data cannot be refined between points, so band edges are linear interpolations of lambda_min
between neighbouring points, and nothing is claimed outside [omega_min, omega_max].
"""

from __future__ import annotations

from typing import Any

import numpy as np

from higs_cli.ni.result import Check, ViolationBand, true_runs
from higs_cli.plant import FrequencyData, StateSpace

_EPS = np.finfo(float).eps


def frd_lambda(frd: FrequencyData) -> tuple[np.ndarray, np.ndarray]:
    """(lambda_min of j(G - G^*) per point, round-off level per point)."""
    G = frd.response
    H = 1j * (G - np.conj(np.swapaxes(G, 1, 2)))
    H = 0.5 * (H + np.conj(np.swapaxes(H, 1, 2)))
    lam = np.linalg.eigvalsh(H)[:, 0]
    tol = 100 * _EPS * np.linalg.norm(G, axis=(1, 2))
    return lam, tol


def frd_analysis(frd: FrequencyData, ss: StateSpace | None = None) -> tuple[dict[str, Any], tuple[ViolationBand, ...]]:
    w = frd.omega_rad_s
    lam, tol = frd_lambda(frd)
    neg = lam < -tol
    bands, runs = [], true_runs(neg)
    K = w.size
    for i, j in runs:
        def cross(a: int, b: int) -> float:  # linear interpolation of the zero between points a, b
            fa, fb = lam[a], lam[b]
            return float(w[a] + (w[b] - w[a]) * fa / (fa - fb)) if fa != fb else float(w[a])

        lo = float(w[0]) if i == 0 else cross(i - 1, i)
        hi = float(w[-1]) if j == K - 1 else cross(j, j + 1)
        k = i + int(np.argmin(lam[i:j + 1]))
        edge = []
        if i == 0:
            edge.append("starts at or below the lowest measured frequency")
        if j == K - 1:
            edge.append("continues to the highest measured frequency (spillover?)")
        cause = "measured data" + (": " + "; ".join(edge) if edge else "")
        bands.append(ViolationBand(lo, hi, float(lam[k]), float(w[k]), cause, "frd"))
    info: dict[str, Any] = {
        "scope": f"measured band only: {w[0]:.6g} .. {w[-1]:.6g} rad/s ({w.size} points)",
        "omega_min_rad_s": float(w[0]), "omega_max_rad_s": float(w[-1]), "points": int(w.size),
        "min_lambda": float(np.min(lam)), "at_rad_s": float(w[int(np.argmin(lam))]),
        "violating_points": int(np.sum(neg)), "source": frd.source,
    }
    if ss is not None:
        from higs_cli.lti import freqresp

        Gm = freqresp(ss, w)
        err = np.linalg.norm(Gm - frd.response, ord=2, axis=(1, 2)) / np.maximum(
            np.linalg.norm(frd.response, ord=2, axis=(1, 2)), 1e-300)
        k = int(np.argmax(err))
        info["model_agreement"] = {"max_rel_error": float(err[k]), "at_rad_s": float(w[k]),
                                   "median_rel_error": float(np.median(err)),
                                   "detail": "||G_model - G_data||_2 / ||G_data||_2 per measured point"}
        info["scatter"], bands = _judge_by_scatter(w, lam, frd.response, Gm, runs, bands)
    else:
        info["scatter"] = None  # without a model the data's noise level is unknown: every violation decides
    return info, tuple(bands)


def _judge_by_scatter(w, lam, Gd, Gm, runs, bands) -> tuple[dict[str, Any] | None, list[ViolationBand]]:
    """Split the data's violation bands into decisive ones and ones within the data's scatter.

    A band is decisive when some point in it has lambda_min < -radius (the scatter radius of
    :mod:`higs_cli.ni.frd_noise`); the others are reported in the returned dict, not as bands.
    """
    from higs_cli.ni.frd_noise import scatter_level

    lev = scatter_level(Gd, Gm)
    if lev is None:
        return None, bands
    decisive, within = [], []
    for (i, j), b in zip(runs, bands):
        ratio = -lam[i:j + 1] / np.maximum(lev.radius[i:j + 1], 1e-300)  # > 1: beyond what the scatter can move
        k = i + int(np.argmax(ratio))
        row = {"lo_rad_s": b.lo_rad_s, "hi_rad_s": b.hi_rad_s, "worst": float(lam[k]), "at_rad_s": float(w[k]),
               "radius": float(lev.radius[k]), "ratio": float(ratio[k - i]), "points": j - i + 1}
        (decisive if ratio[k - i] > 1.0 else within).append((b, row))
    worst = max((r for _, r in decisive + within), key=lambda r: r["ratio"], default=None)
    k0 = int(np.argmin(lam))
    out = {"rule": (f"a data violation is decisive only where lambda_min < -radius, radius = 2 x {lev.kappa:g} x "
                    f"the local rms scatter of the data around the model (running median of second differences "
                    f"of the relative residual over {lev.window} points)"),
           "relative_scatter_median": lev.rel_median, "min_lambda": float(lam[k0]), "at_rad_s": float(w[k0]),
           "radius_at_min_lambda": float(lev.radius[k0]), "worst": worst,
           "within_scatter": [r for _, r in within], "decisive": [r for _, r in decisive],
           "within_points": int(sum(r["points"] for _, r in within))}
    return out, [b for b, _ in decisive]


def data_checks(info: dict[str, Any], bands: tuple[ViolationBand, ...], model_ni: bool) -> list[Check]:
    """The checks of measured data next to a model: NI of the data, and violations against their scatter."""
    sc = info.get("scatter")
    detail = info["scope"]
    if sc and sc["within_points"]:
        detail += f"; {sc['within_points']} point(s) with lambda_min < 0 lie within the data's scatter (next check)"
    out = [Check("j(G - G*) >= 0 over the measured band (data)", not bands, info["min_lambda"], detail)]
    name = "data agree with an NI model within their scatter"
    if sc is None:
        out.append(Check(name, model_ni and not bands, None, f"no scatter level (fewer than {_min_points()} points): "
                         "every measured violation decides"))
        return out
    w = sc["worst"]
    level = f"relative scatter (median) {sc['relative_scatter_median']:.3g}; {sc['rule']}"
    if w is None:
        detail = (f"no measured point has lambda_min < 0 (smallest {sc['min_lambda']:.3g} at {sc['at_rad_s']:.6g} "
                  f"rad/s, scatter radius there {sc['radius_at_min_lambda']:.3g}); {level}")
    else:
        detail = (f"worst violation lambda_min = {w['worst']:.3g} at {w['at_rad_s']:.6g} rad/s, scatter radius there "
                  f"{w['radius']:.3g} (ratio {w['ratio']:.3g}, > 1 decides); {len(sc['within_scatter'])} band(s) "
                  f"within the scatter, {len(sc['decisive'])} beyond; {level}")
    out.append(Check(name, model_ni and not bands, w["worst"] if w else sc["min_lambda"], detail))
    return out


def _min_points() -> int:
    from higs_cli.ni.frd_noise import MIN_POINTS

    return MIN_POINTS
