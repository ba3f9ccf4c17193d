"""The certificate's W evaluated along simulated runs (for `higs simulate` and the property tests)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

# an increase of W counts as real only beyond this fraction of the run's largest |W| terms: the
# sampled loop computes W from states rounded at every step, the continuous engine from exact arcs
# evaluated in float64 (matrix exponentials, root-found switching instants)
REL_ROUNDOFF = 1e-9


@dataclass(frozen=True)
class Storage:
    """W for one engine. Continuous: W(x, u) = x'Px - u'NCx + u'NK^-1u/2 with u the HIGS output;
    discrete: W(z) = z'Pz, z = (x_k, v_k, v_{k-1}, ..., v_{k-d}), v = sat(h) the applied outputs."""

    engine: str
    P: np.ndarray
    C: np.ndarray
    k_h: np.ndarray
    nu: np.ndarray  # continuous only (zeros for discrete)
    delay: int = 0
    limit: tuple[float, ...] = ()  # discrete: output limit per channel (z uses the applied outputs)

    def values(self, x: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(W per sample, the size of its terms per sample) for plant states x (N, n), HIGS outputs h (N, m)."""
        if self.engine == "continuous":
            e = x @ self.C.T
            a = np.einsum("ki,ij,kj->k", x, self.P, x)
            b = np.sum(h * self.nu * e, axis=1)
            c = 0.5 * np.sum(self.nu / self.k_h * h * h, axis=1)
            size = np.einsum("ki,ij,kj->k", np.abs(x), np.abs(self.P), np.abs(x)) + np.abs(b) + np.abs(c)
            return a - b + c, size
        N, m = h.shape
        if self.limit:
            lim = np.asarray(self.limit, float)
            h = np.clip(h, -lim, lim)
        cols = [x]
        for j in range(self.delay + 1):
            hj = np.zeros((N, m))
            hj[j:] = h[:N - j] if j else h
            cols.append(hj)
        z = np.hstack(cols)
        W = np.einsum("ki,ij,kj->k", z, self.P, z)
        size = np.einsum("ki,ij,kj->k", np.abs(z), np.abs(self.P), np.abs(z))
        return W, size

    def increments(self, x: np.ndarray, h: np.ndarray) -> dict[str, Any]:
        """max over the run of W(k+1) - W(k), the round-off level, and whether an increase exceeds it."""
        W, size = self.values(x, h)
        if W.size < 2:
            return {"max_increase": 0.0, "roundoff": 0.0, "flagged": False, "W0": float(W[0]) if W.size else 0.0}
        dW = np.diff(W)
        tol = REL_ROUNDOFF * float(np.max(size))
        i = int(np.argmax(dW))
        return {"max_increase": float(dW[i]), "at_sample": i, "roundoff": tol, "flagged": bool(dW[i] > tol),
                "W0": float(W[0]), "W_end": float(W[-1])}
