"""Physical plant generators with verdicts known from physics.

Collocated force-input / position-output pairs are NI (damped: strictly NI); velocity outputs,
non-collocated pairs and sign flips are not. Used by the tests, the plant library and benchmarks.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from higs_cli.lti.systems import StateSpace


def modal_plant(omega: Sequence[float], zeta: Sequence[float], phi_in: np.ndarray,
                phi_out: np.ndarray | None = None, *, output: str = "position",
                D: np.ndarray | None = None) -> StateSpace:
    """``G(s) = sum_i phi_out[:, i] phi_in[:, i]^T / (s^2 + 2 zeta_i omega_i s + omega_i^2)``.

    ``phi_in`` is (m, modes), ``phi_out`` (p, modes); ``phi_out = phi_in`` (the default) is the
    collocated case. ``output="velocity"`` gives ``s G(s)`` instead (not NI).
    State per mode: (q_i, dq_i/dt).
    """
    omega = np.asarray(omega, float)
    zeta = np.asarray(zeta, float)
    phi_in = np.atleast_2d(np.asarray(phi_in, float))
    phi_out = phi_in if phi_out is None else np.atleast_2d(np.asarray(phi_out, float))
    k = omega.size
    A = np.zeros((2 * k, 2 * k))
    B = np.zeros((2 * k, phi_in.shape[0]))
    C = np.zeros((phi_out.shape[0], 2 * k))
    for i in range(k):
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i] = -omega[i] ** 2
        A[2 * i + 1, 2 * i + 1] = -2 * zeta[i] * omega[i]
        B[2 * i + 1] = phi_in[:, i]
        if output == "position":
            C[:, 2 * i] = phi_out[:, i]
        elif output == "velocity":
            C[:, 2 * i + 1] = phi_out[:, i]
        else:
            raise ValueError("output must be 'position' or 'velocity'")
    Dm = np.zeros((C.shape[0], B.shape[1])) if D is None else np.asarray(D, float)
    return StateSpace(A, B, C, Dm)


def mass_spring_chain(masses: Sequence[float], springs: Sequence[float], dampers: Sequence[float],
                      force_at: Sequence[int], measure_at: Sequence[int] | None = None,
                      *, output: str = "position", grounded: bool = True) -> StateSpace:
    """A chain of masses joined by springs/dampers; spring 0 (and damper 0) ties mass 0 to ground.

    Forces act on masses ``force_at``; positions (or velocities) of ``measure_at`` are measured.
    ``measure_at == force_at`` (the default) is collocated.
    """
    m = np.asarray(masses, float)
    n = m.size
    kk = np.asarray(springs, float)
    cc = np.asarray(dampers, float)
    if kk.size != n or cc.size != n:
        raise ValueError("need one spring and one damper per mass (element i joins mass i-1 and i)")
    K = np.zeros((n, n))
    Cd = np.zeros((n, n))
    for i in range(n):
        for M, val in ((K, kk[i]), (Cd, cc[i])):
            M[i, i] += val
            if i > 0:
                M[i - 1, i - 1] += val
                M[i - 1, i] -= val
                M[i, i - 1] -= val
            elif not grounded:
                M[i, i] -= val
    Minv = np.diag(1.0 / m)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ Cd]])
    force_at = list(force_at)
    measure_at = force_at if measure_at is None else list(measure_at)
    B = np.zeros((2 * n, len(force_at)))
    for j, idx in enumerate(force_at):
        B[n + idx, j] = 1.0 / m[idx]
    C = np.zeros((len(measure_at), 2 * n))
    for i, idx in enumerate(measure_at):
        C[i, idx if output == "position" else n + idx] = 1.0
    return StateSpace(A, B, C, np.zeros((C.shape[0], B.shape[1])))


def random_collocated_modal(rng: np.random.Generator, n_modes: int, n_ports: int, *,
                            omega_range: tuple[float, float] = (1.0, 1e4),
                            zeta_range: tuple[float, float] = (1e-3, 0.1),
                            undamped: bool = False) -> StateSpace:
    """A random collocated modal plant (NI; strictly NI when damped and ``n_modes >= n_ports``)."""
    lo, hi = np.log10(omega_range[0]), np.log10(omega_range[1])
    omega = np.sort(10 ** rng.uniform(lo, hi, n_modes))
    zeta = np.zeros(n_modes) if undamped else 10 ** rng.uniform(np.log10(zeta_range[0]), np.log10(zeta_range[1]), n_modes)
    phi = rng.normal(size=(n_ports, n_modes))
    return modal_plant(omega, zeta, phi)
