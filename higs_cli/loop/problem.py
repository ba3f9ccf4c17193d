"""The loop data every certificate works on: the plant in scaled modal coordinates, time normalized.

x = T z (the coordinates of :func:`higs_cli.ni.scaling.modal_coordinates`) and s = w0 s_hat with
w0 = max |eig A|: then A_hat = Tinv A T / w0 has eigenvalues of size <= 1, and every LMI and
frequency test is solved on O(1) data. Frequencies in this package's internals are normalized
(omega_hat = omega / w0); results report rad/s. The nu multiplier scales as nu_hat = w0 nu.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from higs_cli.errors import InputError
from higs_cli.plant import StateSpace


@dataclass(frozen=True)
class LoopData:
    """A strictly proper square plant ready for the loop certificate (see the module docstring)."""

    ss: StateSpace  # original coordinates
    T: np.ndarray  # x = T z
    Tinv: np.ndarray
    w0: float
    A: np.ndarray  # A_hat = Tinv A T / w0
    B: np.ndarray  # B_hat = Tinv B / w0
    C: np.ndarray  # C_hat = C T
    poles_hat: np.ndarray
    G0: np.ndarray  # G(0), original = normalized (a DC gain has no time unit)

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def m(self) -> int:
        return self.B.shape[1]

    @property
    def hurwitz(self) -> bool:
        return bool(np.all(self.poles_hat.real < 0))

    @property
    def spectral_abscissa_rad_s(self) -> float:
        return float(np.max(self.poles_hat.real) * self.w0)

    def G(self, omega_hat: np.ndarray) -> np.ndarray:
        """G(j omega_hat w0) stack (nf, m, m) from the scaled data (a solve per frequency)."""
        w = np.atleast_1d(np.asarray(omega_hat, float))
        M = 1j * w[:, None, None] * np.eye(self.n)[None] - self.A[None]
        X = np.linalg.solve(M, np.broadcast_to(self.B, (w.size,) + self.B.shape))
        return self.C[None] @ X


def loop_data(ss: StateSpace, source: str = "plant") -> LoopData:
    """Validate a plant for the loop certificate and build its scaled data.

    Raises
    ------
    InputError
        Not square, ``D != 0`` (the HIGS loop would be algebraic) or a pole at the origin
        (the certificate needs ``det A != 0``: G(0) and the DC part of the sector argument).
    """
    from higs_cli.ni.scaling import modal_coordinates

    p, m = ss.n_outputs, ss.n_inputs
    if p != m:
        raise InputError(source, "state_space", f"the loop certificate needs a square plant (got {p} outputs x {m} inputs)")
    if ss.n_states == 0:
        raise InputError(source, "state_space.A", "the loop certificate needs a dynamic plant (at least one state)")
    if np.any(ss.D != 0):
        raise InputError(source, "state_space.D", "the loop certificate needs D = 0 (with feedthrough the HIGS "
                         "input depends on its own output: an algebraic loop no theorem here covers)")
    poles = np.linalg.eigvals(ss.A)
    scale = max(float(np.max(np.abs(poles))), 1e-300)
    if np.min(np.abs(poles)) <= 1e-10 * scale:
        raise InputError(source, "state_space.A", "has a pole at the origin: the loop certificate needs det A != 0 "
                         "(an integrator in the plant leaves the sector without a DC bound and the Lyapunov "
                         "function without a strict decrease)")
    co = modal_coordinates(ss.A, ss.B, ss.C)
    Az, Bz, Cz = co.transform(ss.A, ss.B, ss.C)
    w0 = scale
    G0 = -ss.C @ np.linalg.solve(ss.A, ss.B)
    return LoopData(ss, co.T, co.Tinv, w0, Az / w0, Bz / w0, Cz, poles / w0, G0)


def gain_mode_abscissa(data: LoopData, k_h: np.ndarray) -> float:
    """Largest real part (rad/s) of eig(A + B K C): the loop with every HIGS in gain mode."""
    K = np.diag(np.asarray(k_h, float))
    return float(np.max(np.linalg.eigvals(data.A + data.B @ K @ data.C).real) * data.w0)


SCALE_CAP = 1e6  # gain_mode_limit reports inf when A + c B K C is still Hurwitz at c = SCALE_CAP


def gain_mode_limit(data: LoopData, k_h: np.ndarray) -> float:
    """sup of c such that A + s B K C is Hurwitz for every s in [0, c] (inf if it stays Hurwitz up to the cap)."""
    if not data.hurwitz:
        return 0.0
    hi = 1.0
    while gain_mode_abscissa(data, hi * k_h) < 0:
        hi *= 2.0
        if hi > SCALE_CAP:
            return float("inf")
    lo = 0.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if gain_mode_abscissa(data, mid * k_h) < 0:
            lo = mid
        else:
            hi = mid
    return lo


def largest_scale(test: Callable[[float], bool], cap: float, rel: float) -> float:
    """Bisection for the largest c in (0, cap) with test(c) true (0 when none was found)."""
    if test(1.0):
        lo, hi = 1.0, None
        while hi is None:
            c = min(2.0 * lo, cap)
            if c <= lo * (1 + rel):
                return lo
            if test(c):
                lo = c
            else:
                hi = c
    else:
        lo, hi = 0.0, min(1.0, cap)
    for _ in range(60):
        if hi - lo <= rel * hi:
            break
        mid = 0.5 * (lo + hi)
        if test(mid):
            lo = mid
        else:
            hi = mid
    return lo


def end_points(c: float, rel: float, count: int = 5) -> list[float]:
    """Scales at which the gain range's full certificate is tried, from the bisection's end point c down.

    The bisection decides with the frequency test; close to its end the SPR margin is small and the
    Lyapunov step may fail there, so the full certificate is tried at c (1 - rel 4^i)."""
    return [c * (1 - rel * 4.0 ** i) for i in range(count) if rel * 4.0 ** i < 1]
