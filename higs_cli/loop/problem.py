"""The loop data every certificate works on: the plant in scaled modal coordinates, time normalized.

x = T z (the coordinates of :func:`higs_cli.ni.scaling.modal_coordinates`) and s = w0 s_hat with
w0 = max |eig A|: then A_hat = Tinv A T / w0 has eigenvalues of size <= 1, and every LMI and
frequency test is solved on O(1) data. Frequencies in this package's internals are normalized
(omega_hat = omega / w0); results report rad/s. The nu multiplier scales as nu_hat = w0 nu.
"""

from __future__ import annotations

from dataclasses import dataclass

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
