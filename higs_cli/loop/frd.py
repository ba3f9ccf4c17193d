"""The frequency test on measured data: He Z(jw) > 0 at the measured points only.

Measured data cannot show anything outside their band (nor between their points), so the best
this gives is ``certified_on_measured_band``, never ``certified``.
"""

from __future__ import annotations

import numpy as np

from higs_cli.loop.multipliers import he_z
from higs_cli.loop.sdp import LMIBlock, maximize_margin
from higs_cli.plant import FrequencyData


def frd_multipliers(frd: FrequencyData, k_h: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float, float]:
    """(tau, nu [s], grid optimum t, recomputed min lambda_min He Z over the data, where [rad/s])."""
    w = frd.omega_rad_s
    G = frd.response
    m = G.shape[1]
    w0 = float(w[-1])
    wh = w / w0
    E = np.array([np.diag(np.eye(m)[i]) for i in range(m)])
    blocks = []
    for g, om in zip(G, wh):
        Ft = E - 0.5 * ((E * k_h[:, None, None]) @ g[None] + np.conj(np.swapaxes((E * k_h[:, None, None]) @ g[None], 1, 2)))
        X = 1j * om * (E @ g[None])
        Fn = 0.5 * (X + np.conj(np.swapaxes(X, 1, 2)))
        blocks.append(LMIBlock(np.zeros((m, m), complex), np.concatenate([Ft, Fn])))
    sol = maximize_margin(blocks, np.zeros(2 * m), np.concatenate([np.ones(m), np.full(m, 1e9)]))
    v = np.clip(sol.v, 0, None)
    tau, nu_hat = v[:m], v[m:]
    lam = np.linalg.eigvalsh(he_z(G, wh, k_h, tau, nu_hat))[:, 0]
    i = int(np.argmin(lam))
    return tau, nu_hat / w0, sol.t, float(lam[i]), float(w[i])
