"""How far the scatter of measured data can move lambda_min of j(G - G^*) at each measured point.

With a model G_m, the residual R_k = (G_data - G_m)(j w_k) / ||G_m(j w_k)||_2 has a part that is smooth
in frequency (model error, a delay, a missing mode) and scatter that changes from point to point
(measurement noise). Second differences along the frequency axis remove the smooth part: for scatter
uncorrelated between neighbouring points with rms sigma, R_{k-1} - 2 R_k + R_{k+1} has rms sqrt(6) sigma,
while a smooth residual adds only its curvature. A running median over a window keeps the level robust
to the few points where the model error itself changes fast (at a resonance, at a step in the data).

The radius: for Hermitian H and E, |lambda_min(H + E) - lambda_min(H)| <= ||E||_2, and for
E = j(dG - dG^*), ||E||_2 <= 2 ||dG||_2 <= 2 ||dG||_F. Scatter of rms sigma exceeds kappa sigma at one
point with probability exp(-kappa^2) for one complex Gaussian entry (1e-7 for kappa = 4), so a data
violation smaller than 2 kappa sigma is one the data cannot resolve from noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KAPPA = 4.0  # noise multiples: P(|e| > 4 sigma) = exp(-16) per point for complex Gaussian scatter
WINDOW = 21  # points in the running median (odd); a resonance or a step spans only a few of them
MIN_POINTS = 7  # fewer points than this: no scatter level is estimated


@dataclass(frozen=True)
class ScatterLevel:
    """Local scatter of the data around the model, per measured point.

    ``sigma`` is the rms scatter (Frobenius norm, absolute units of G), ``radius`` = 2 ``kappa`` ``sigma``
    is how far that scatter can move lambda_min(j(G - G^*)), ``rel_median`` the median of
    sigma / ||G_model||_2 over the band (the relative noise level).
    """

    sigma: np.ndarray
    radius: np.ndarray
    rel_median: float
    window: int
    kappa: float


def _running_median(a: np.ndarray, window: int) -> np.ndarray:
    h = window // 2
    return np.array([np.median(a[max(0, k - h):k + h + 1]) for k in range(a.size)])


def scatter_level(G_data: np.ndarray, G_model: np.ndarray, *, window: int = WINDOW,
                  kappa: float = KAPPA) -> ScatterLevel | None:
    """Local scatter level of ``G_data`` around ``G_model`` (both shape (K, p, m)), or None (K < 7).

    Parameters
    ----------
    G_data, G_model : numpy.ndarray
        Measured and model responses at the same K frequencies, in increasing order.
    window : int
        Points in the running median of the squared second differences.
    kappa : float
        Radius in multiples of the rms scatter, doubled for j(dG - dG^*).

    Returns
    -------
    ScatterLevel or None
    """
    from scipy.stats import chi2

    K, p, m = G_data.shape
    if K < MIN_POINTS:
        return None
    scale = np.linalg.norm(G_model, ord=2, axis=(1, 2))
    scale = np.maximum(scale, 1e-300 + 1e-12 * float(np.max(scale)))
    R = (G_data - G_model) / scale[:, None, None]
    d2 = R[:-2] - 2 * R[1:-1] + R[2:]
    s2 = np.sum(np.abs(d2) ** 2, axis=(1, 2)) / 6.0  # per interior point: estimates ||e||_F^2
    s2 = s2[np.clip(np.arange(K) - 1, 0, K - 3)]  # the end points take their neighbour's value
    dof = 2 * p * m  # real degrees of freedom of the complex entries
    med_over_mean = float(chi2.ppf(0.5, dof)) / dof  # median of chi2 / its mean: the median is not the rms
    rel = np.sqrt(_running_median(s2, window) / med_over_mean)
    sigma = rel * scale
    return ScatterLevel(sigma, 2.0 * kappa * sigma, float(np.median(rel)), window, kappa)
