"""Exact decision that Z(s) = T - T K G(s) + s N G(s) is strictly positive real.

Z has the realization (A, B, Cz, Dz) with Cz = N C A - T K C and Dz = T + N C B (s G = CB + CA(sI-A)^-1 B).
With A Hurwitz, Z is SPR iff He Z(0) > 0, He Z(inf) = He Dz > 0 and det He Z(jw) != 0 for every
w > 0 (He Z cannot change sign without passing through a singular point). The singular
frequencies are the imaginary eigenvalues of the Hamiltonian of Z(s) + Z(-s)^T; a computed list of
eigenvalues is never trusted alone. The certify machinery for the plant does the rest: Z/s has
j(Z/s - (Z/s)^*) = 2 He Z / w, so :func:`higs_cli.ni.bands.scan_bands` applied to a realization of Z/s,
with the Hamiltonian candidates, cuts the axis at every candidate and mode, samples each interval
and both sides of every candidate, and brackets and refines every sign change it sees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from higs_cli.loop.multipliers import he, he_z
from higs_cli.loop.problem import LoopData
from higs_cli.plant import StateSpace

_EPS = np.finfo(float).eps


@dataclass(frozen=True)
class SPRDecision:
    spr: bool
    margin: float  # min over [0, inf] of lambda_min He Z (normalized data: same numbers as original)
    at_omega_hat: float  # where (inf: at infinity)
    at_zero: float
    at_inf: float
    tol: float  # round-off level the margin is compared with
    violations: tuple[tuple[float, float | None, float, float], ...]  # (lo, hi, worst, at) normalized
    candidates: tuple[float, ...]
    evaluations: int
    reason: str


def z_realization(data: LoopData, k_h: np.ndarray, tau: np.ndarray, nu_hat: np.ndarray):
    T, N, K = np.diag(tau), np.diag(nu_hat), np.diag(k_h)
    Cz = N @ data.C @ data.A - T @ K @ data.C
    Dz = T + N @ data.C @ data.B
    return Cz, Dz


def hamiltonian_candidates(A: np.ndarray, B: np.ndarray, Cz: np.ndarray, Dz: np.ndarray) -> np.ndarray:
    """omega > 0 where det(Z + Z^*)(j omega) may vanish: imaginary eigenvalues of the Hamiltonian
    (kept generously; every one is then sign-checked)."""
    R = Dz + Dz.T
    try:
        Ri = np.linalg.inv(R)
    except np.linalg.LinAlgError:
        return np.empty(0)
    H = np.block([[A - B @ Ri @ Cz, -B @ Ri @ B.T], [Cz.T @ Ri @ Cz, -A.T + Cz.T @ Ri @ B.T]])
    ev = np.linalg.eigvals(H)
    ev = ev[np.isfinite(ev) & (np.abs(ev) > 1e-12)]
    ev = ev[np.abs(ev.real) <= 0.05 * np.abs(ev) + 1e-9]
    return np.unique(np.abs(ev.imag[ev.imag != 0]))


def _z_over_s(data: LoopData, Cz: np.ndarray, Dz: np.ndarray) -> StateSpace:
    """A realization of Z(s)/s: Z(0)/s + Cz A^-1 (sI - A)^-1 B."""
    n, m = data.n, data.m
    Ainv_B = np.linalg.solve(data.A, data.B)
    Z0 = Dz - Cz @ Ainv_B
    At = np.zeros((n + m, n + m))
    At[:n, :n] = data.A
    Bt = np.vstack([data.B, np.eye(m)])
    Ct = np.hstack([np.linalg.solve(data.A.T, Cz.T).T, Z0])
    return StateSpace(At, Bt, Ct, np.zeros((m, m)))


def min_eig_he_z(data: LoopData, k_h, tau, nu_hat, omega_hat: np.ndarray) -> np.ndarray:
    om = np.atleast_1d(np.asarray(omega_hat, float))
    return np.linalg.eigvalsh(he_z(data.G(om), om, k_h, tau, nu_hat))[:, 0]


def decide(data: LoopData, k_h: np.ndarray, tau: np.ndarray, nu_hat: np.ndarray, *, scan: bool = True) -> SPRDecision:
    """Is Z SPR for these multipliers? With the margin, where it is smallest, and the violations.

    ``scan=False`` (used inside the gain bisection, whose end point is re-decided with the scan)
    skips :func:`higs_cli.ni.bands.scan_bands` and keeps the Hamiltonian candidates, the points beside
    them and the dense net."""
    from scipy.optimize import minimize_scalar

    from higs_cli.ni.bands import scan_bands

    k_h, tau, nu_hat = (np.asarray(v, float) for v in (k_h, tau, nu_hat))
    Cz, Dz = z_realization(data, k_h, tau, nu_hat)
    at_inf = float(np.linalg.eigvalsh(he(Dz))[0])
    Z0 = Dz - Cz @ np.linalg.solve(data.A, data.B)
    # He Z(0) = He(T - T K G(0)) directly: nu does not act at w = 0, and the realization's Z(0)
    # cancels terms of size nu when nu is large
    at_zero = float(np.linalg.eigvalsh(he(np.diag(tau) - np.diag(tau * k_h) @ data.G0))[0])
    size = max(np.linalg.norm(Dz), np.linalg.norm(Z0), np.max(tau, initial=0.0), 1e-300)
    tol = 1e3 * (data.n + data.m) * _EPS * size
    cands = hamiltonian_candidates(data.A, data.B, Cz, Dz)
    if scan:
        gt = _z_over_s(data, Cz, Dz)
        poles = np.concatenate([data.poles_hat, np.zeros(data.m)])
        sc = scan_bands(gt, poles, cands)
        om_scan, bands, n_eval = sc.omega_eval, sc.bands, sc.evaluations
    else:
        om_scan, bands, n_eval = np.empty(0), (), 0
    # a second, denser net evaluated directly on Z (vectorized): the margin, and a safety net
    mags = np.abs(data.poles_hat)
    net = np.logspace(np.log10(np.min(mags)) - 3, 3, 600)
    side = np.concatenate([cands * (1 - 1e-4), cands * (1 + 1e-4)])
    om = np.unique(np.concatenate([om_scan, cands, side, net, mags]))
    lam = min_eig_he_z(data, k_h, tau, nu_hat, om)
    i = int(np.argmin(lam))
    w_at, margin = float(om[i]), float(lam[i])
    if 0 < i < om.size - 1:  # refine the smallest value between its neighbours
        f = lambda u: float(min_eig_he_z(data, k_h, tau, nu_hat, np.array([np.exp(u)]))[0])  # noqa: E731
        r = minimize_scalar(f, bounds=(np.log(om[i - 1]), np.log(om[i + 1])), method="bounded",
                            options={"xatol": 1e-10})
        if r.fun < margin:
            w_at, margin = float(np.exp(r.x)), float(r.fun)
    if at_inf < margin:
        w_at, margin = float("inf"), at_inf
    if at_zero < margin:
        w_at, margin = 0.0, at_zero
    viol = tuple((b.lo_rad_s or 0.0, b.hi_rad_s, b.worst * (b.at_rad_s / 2), b.at_rad_s) for b in bands)
    if not viol and lam[i] < -tol:  # the dense net saw what the scan did not
        viol = ((float(om[max(i - 1, 0)]), float(om[min(i + 1, om.size - 1)]), float(lam[i]), float(om[i])),)
    if viol:
        reason = f"He Z(jw) is not positive definite on {len(viol)} band(s)"
    elif at_inf <= tol:
        reason = "He Z(inf) = He(T + N C B) is not positive definite"
    elif at_zero <= tol:
        reason = "He Z(0) = He(T - T K G(0)) is not positive definite"
    elif margin <= tol:
        reason = f"min lambda_min He Z = {margin:.3g} is not above the round-off level {tol:.2g}"
    else:
        reason = ""
    spr = (not viol) and margin > tol
    return SPRDecision(bool(spr), margin, w_at, at_zero, at_inf, tol, viol, tuple(float(c) for c in cands),
                       int(n_eval + om.size), reason)
