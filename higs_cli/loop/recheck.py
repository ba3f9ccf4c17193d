"""Re-check of a loop certificate in the plant's own coordinates, in 50-digit arithmetic.

The certificate is searched for in scaled modal coordinates (:mod:`higs_cli.loop.problem`), whose
transform can be ill-conditioned. The published object is ``P`` in the coordinates of the plant
file, with the multipliers; this module rebuilds both LMI matrices from exactly those numbers and
the plant file's ``A, B, C`` (every float64 taken as the exact binary number it is, products and
sums in 50 digits, the sampled plant's ZOH by a 50-digit matrix exponential), then applies the
diagonal congruence ``D M D`` with ``D_ii = |M_ii|^-1/2`` (same inertia as ``M``, entries of order
one). Its extreme eigenvalue is the reported margin: in float64 when it clears the round-off level
of the scaled matrix by far, otherwise in 50 digits. Deterministic on every CPU: float64 decides
only when its error is orders of magnitude below the margin.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

DPS = 50
_EPS = np.finfo(float).eps


@dataclass(frozen=True)
class PlantCheck:
    """Extreme eigenvalues of the diagonally scaled LMI matrices in the plant's coordinates."""

    decrease_max_eig: float  # must be < 0
    positivity_min_eig: float  # must be > 0
    P_min_eig: float  # of D P D (reported; positivity of the LMI implies P > 0)
    precision: str  # "float64 after 50-digit assembly" or "50 digits"

    @property
    def passed(self) -> bool:
        return self.decrease_max_eig < 0 < self.positivity_min_eig

    def to_dict(self) -> dict[str, Any]:
        return {"decrease_max_eig": self.decrease_max_eig, "positivity_min_eig": self.positivity_min_eig,
                "P_min_eig": self.P_min_eig, "passed": self.passed, "precision": self.precision,
                "coordinates": "plant file, diagonally scaled (D M D, D_ii = |M_ii|^-1/2)"}


def _mp(a) -> np.ndarray:
    import mpmath as mp

    a = np.asarray(a, float)
    out = np.empty(a.shape, object)
    for idx, v in np.ndenumerate(a):
        out[idx] = mp.mpf(float(v))
    return out


def _extreme(M: np.ndarray, largest: bool) -> tuple[float, bool]:
    """(extreme eigenvalue of D M D, decided in float64?) for a symmetric object matrix M."""
    import mpmath as mp

    n = M.shape[0]
    d = np.array([1 / mp.sqrt(abs(M[i, i])) if M[i, i] != 0 else mp.mpf(1) for i in range(n)], object)
    S = M * np.outer(d, d)
    Sf = np.array(S.tolist(), float)
    Sf = 0.5 * (Sf + Sf.T)
    lam = np.linalg.eigvalsh(Sf)
    v = float(lam[-1] if largest else lam[0])
    tol = 1e3 * n * _EPS * max(float(np.linalg.norm(Sf)), 1.0)  # float64 errors are ~n eps ||S||
    if abs(v) > tol:
        return v, True
    E = mp.eigsy(mp.matrix(S.tolist()), eigvals_only=True)
    vals = [E[i] for i in range(n)]
    return float(max(vals) if largest else min(vals)), False


def _result(Md: np.ndarray, Mp: np.ndarray, P: np.ndarray) -> PlantCheck:
    import mpmath as mp

    with mp.workdps(DPS):
        dmax, f1 = _extreme(0.5 * (Md + Md.T), True)
        pmin, f2 = _extreme(0.5 * (Mp + Mp.T), False)
        Pmin, _ = _extreme(0.5 * (P + P.T), False)
    return PlantCheck(dmax, pmin, Pmin, "float64 after 50-digit assembly" if f1 and f2 else "50 digits")


def continuous(ss, k_h, tau, nu, tau_p, P) -> PlantCheck:
    """Re-check (P, tau, nu [s], tau' [plant units]) of the continuous certificate on the plant ``ss``."""
    import mpmath as mp

    from higs_cli.loop.lyapunov import lmi_forms

    with mp.workdps(DPS):
        A, B, C, Pm = _mp(ss.A), _mp(ss.B), _mp(ss.C), _mp(P)
        Md, Mp = lmi_forms(A, B, C, _mp(k_h), _mp(tau), _mp(nu), Pm, _mp(tau_p))
    return _result(Md, Mp, Pm)


def zoh_mp(ss, sample_rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order hold (Ad, Bd) of ``ss`` in 50 digits: expm([[A, B], [0, 0]] T)."""
    import mpmath as mp

    n, m = ss.A.shape[0], ss.B.shape[1]
    with mp.workdps(DPS):
        dt = 1 / mp.mpf(float(sample_rate_hz))
        M = mp.zeros(n + m, n + m)
        for i in range(n):
            for j in range(n):
                M[i, j] = mp.mpf(float(ss.A[i, j])) * dt
            for j in range(m):
                M[i, n + j] = mp.mpf(float(ss.B[i, j])) * dt
        E = mp.expm(M)
        out = np.array(E.tolist(), object)
    return out[:n, :n], out[:n, n:]


def discrete(ss, sample_rate_hz: float, delay: int, k_h, a, b, c, a_pos, P) -> PlantCheck:
    """Re-check (P in z = (x, h_k, ..., h_k-d) with the plant's x, multipliers) of the sampled certificate."""
    import mpmath as mp

    from higs_cli.loop.discrete import SampledLoop, forms

    Ad, Bd = zoh_mp(ss, sample_rate_hz)
    with mp.workdps(DPS):
        sl = SampledLoop(Ad, Bd, _mp(ss.C), int(delay), ss.A.shape[0], ss.B.shape[1])
        Pm = _mp(P)
        Md, Mp = forms(sl, _mp(k_h), Pm, _mp(a), _mp(b), _mp(c), _mp(a_pos))
    return _result(Md, Mp, Pm)
