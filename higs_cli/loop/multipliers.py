"""The multipliers (tau, nu) of the loop certificate, found on a frequency grid.

He Z(j w) = T - He(T K G) + He(j w N G) is affine in (tau, nu), so "He Z >= t I at every grid
point, at w = 0 and at w = inf" is an LMI in 2m unknowns (for SISO each block is a scalar: an LP).
Maximizing t gives the most robust multipliers the grid knows of; the grid is a relaxation, so
t <= 0 on the grid proves that no diagonal multipliers exist, while t > 0 proves nothing until
:mod:`higs_cli.loop.spr` has decided the whole axis (cutting planes add the frequencies it refutes).
All frequencies normalized (omega_hat, nu_hat), see :mod:`higs_cli.loop.problem`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from higs_cli.loop.problem import LoopData
from higs_cli.loop.sdp import LMIBlock, maximize_margin

NU_MAX = 1e9  # nu_hat bound (tau <= 1): keeps the conic problem bounded, far beyond any plant here


def he(M: np.ndarray) -> np.ndarray:
    """Hermitian part (M + M^*)/2 of a matrix or a stack of matrices."""
    return 0.5 * (M + np.conj(np.swapaxes(M, -1, -2)))


def he_z(G: np.ndarray, omega_hat: np.ndarray, k_h: np.ndarray, tau: np.ndarray, nu_hat: np.ndarray) -> np.ndarray:
    """He Z(j omega) for a stack G (nf, m, m): T - He(T K G) + He(j omega N G)."""
    T = np.diag(tau)
    TK = np.diag(tau * k_h)
    N = np.diag(nu_hat)
    w = np.asarray(omega_hat, float)[:, None, None]
    return T[None] - he(TK[None] @ G) + he(1j * w * (N[None] @ G))


def tau_nu_shares(G: np.ndarray, omega_hat: np.ndarray, k_h: np.ndarray, tau: np.ndarray,
                  nu_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lambda_min of the tau part T - He(TKG), lambda_min of the nu part He(j w N G)) per frequency."""
    T = np.diag(tau)
    TK = np.diag(tau * k_h)
    N = np.diag(nu_hat)
    w = np.asarray(omega_hat, float)[:, None, None]
    a = np.linalg.eigvalsh(T[None] - he(TK[None] @ G))[:, 0]
    b = np.linalg.eigvalsh(he(1j * w * (N[None] @ G)))[:, 0]
    return a, b


def initial_grid(data: LoopData, per_decade: int = 12) -> np.ndarray:
    """Normalized frequencies: a log net over the modes' span and each mode's peak and half-power points."""
    mags = np.abs(data.poles_hat)
    lo, hi = 1e-3 * np.min(mags), 1e2
    net = np.logspace(np.log10(lo), np.log10(hi), max(int(per_decade * np.log10(hi / lo)), 8))
    pts = [net]
    for lam in data.poles_hat:
        if lam.imag > 0:
            z = min(-lam.real / abs(lam), 0.5)
            w = abs(lam.imag)
            pts.append(w * (1 + np.array([-3, -1, -0.5, 0, 0.5, 1, 3]) * z))
    om = np.unique(np.concatenate(pts))
    return om[om > 0]


@dataclass(frozen=True)
class GridMultipliers:
    tau: np.ndarray
    nu_hat: np.ndarray
    t_grid: float  # min over the grid (and 0, inf) of lambda_min He Z: > 0 is necessary
    status: str
    grid_points: int


SOLVED = ("Solved", "AlmostSolved", "exact")


def search_siso(data: LoopData, k: float, omega_hat: np.ndarray) -> GridMultipliers:
    """SISO, exactly: tau = 1 (He Z(0) = tau (1 - k G(0)) forces tau > 0), q = nu_hat / k, and
    f(q) = min over the grid, 0 and inf of He Z = 1 - k Re G - q k w Im G is concave piecewise linear.
    Each frequency bounds q from below (w Im G < 0) or above (w Im G > 0); the grid admits some q
    iff max lower < min upper and 1 - k G(0) > 0. No solver status involved."""
    from scipy.optimize import minimize_scalar

    G = data.G(omega_hat)[:, 0, 0]
    cb = float(data.C[0] @ data.B[:, 0])
    if abs(cb) <= 1e-12 * np.linalg.norm(data.C) * np.linalg.norm(data.B):
        cb = 0.0  # round-off of an exact zero (relative degree 2) must not cap q
    a = np.concatenate([1.0 - k * G.real, [1.0 - k * float(data.G0[0, 0]), 1.0]])
    b = np.concatenate([k * omega_hat * G.imag, [0.0, -k * cb]])

    def f(q: float) -> float:
        return float(np.min(a - q * b))

    neg, pos = b < 0, b > 0
    lo = max([0.0] + list(a[neg] / b[neg]))  # a - q b > 0 with b < 0: q > a / b
    ups = a[pos] / b[pos]
    hi = float(np.min(ups)) if ups.size else np.inf
    if not np.isfinite(hi):
        big = max(lo, 1.0) * 1e12
        sup = f(big)
        qa, qb = lo, big
        for _ in range(200):  # f is nondecreasing here: the smallest q with half the supremum
            mid = np.sqrt(max(qa, 1e-300) * qb) if qa > 0 else qb * 1e-12
            if f(mid) >= 0.5 * sup:
                qb = mid
            else:
                qa = mid
            if qb - qa <= 1e-9 * qb:
                break
        q = qb
    elif hi <= lo:
        q = lo if np.isfinite(lo) else 0.0
    else:
        r = minimize_scalar(lambda v: -f(v), bounds=(lo, hi), method="bounded", options={"xatol": 1e-12 * max(hi, 1.0)})
        q = float(r.x)
        fq = f(q)
        if fq > 0:  # on [lo, q] f is nondecreasing: the smallest q with half the best margin (no plateau drift)
            qa, qb = lo, q
            for _ in range(200):
                mid = 0.5 * (qa + qb)
                if f(mid) >= 0.5 * fq:
                    qb = mid
                else:
                    qa = mid
                if qb - qa <= 1e-9 * max(qb, 1e-300):
                    break
            q = qb
    t = f(q)
    return GridMultipliers(np.array([1.0]), np.array([q * k]), t, "exact", int(omega_hat.size))


def search(data: LoopData, k_h: np.ndarray, omega_hat: np.ndarray) -> GridMultipliers:
    """Maximize t subject to He Z >= t I on the grid, at 0 and at infinity; 0 <= tau <= 1.

    SISO is solved exactly (:func:`search_siso`); MIMO by the conic solver, retried with tighter
    bounds on nu when it does not converge (``status`` then tells; callers must not read a failed
    solve as infeasibility)."""
    m = data.m
    k_h = np.asarray(k_h, float)
    if m == 1:
        return search_siso(data, float(k_h[0]), np.asarray(omega_hat, float))
    for nu_max in (NU_MAX, 1e6, 1e4):
        out = _search_mimo(data, k_h, omega_hat, nu_max)
        if out.status in SOLVED:
            return out
    return out


def grid_block(G: np.ndarray, omega_hat: np.ndarray, k_h: np.ndarray) -> LMIBlock:
    """He Z(j omega) >= t I at each frequency of a stack G (nf, m, m), affine in v = (tau, nu_hat)."""
    m = k_h.size
    Es = np.array([np.diag(np.eye(m)[i]) for i in range(m)])  # (m, m, m)
    Ft = Es[None] - he((Es * k_h[:, None, None])[None] @ G[:, None])  # (nf, m, m, m)
    Fn = he(1j * np.asarray(omega_hat, float)[:, None, None, None] * (Es[None] @ G[:, None]))
    return LMIBlock(np.zeros((G.shape[0], m, m), complex), np.concatenate([Ft, Fn], axis=1))


def infinity_block(CB: np.ndarray) -> LMIBlock:
    """He Z(inf) = T + He(N C B) >= t I (``CB`` in the normalized units of nu_hat)."""
    m = CB.shape[0]
    E = [np.diag(np.eye(m)[i]) for i in range(m)]
    return LMIBlock(np.zeros((m, m)), np.array([E[i] for i in range(m)] + [he(E[i] @ CB) for i in range(m)]))


def _search_mimo(data: LoopData, k_h: np.ndarray, omega_hat: np.ndarray, nu_max: float) -> GridMultipliers:
    m = data.m
    E = [np.diag(np.eye(m)[i]) for i in range(m)]
    # w = 0 (nu does not act) and w = inf (Z -> T + N C B)
    F0 = [E[i] - he(E[i] @ np.diag(k_h) @ data.G0) for i in range(m)] + [np.zeros((m, m))] * m
    blocks = [LMIBlock(np.zeros((m, m)), np.array(F0)), infinity_block(data.C @ data.B),
              grid_block(data.G(omega_hat), omega_hat, k_h)]
    lower = np.zeros(2 * m)
    upper = np.concatenate([np.ones(m), np.full(m, nu_max)])
    sol = maximize_margin(blocks, lower, upper, t_max=1.0)
    if sol.t > 0:
        # second stage: the smallest nu that keeps half the margin. The LMI is homogeneous and
        # nothing else bounds nu, and a needlessly large nu makes P large and the checks coarse
        cost = np.concatenate([np.zeros(m), np.ones(m)])
        s2 = maximize_margin(blocks, lower, upper, t_max=1.0, cost=cost / max(np.sum(sol.v[m:]), 1e-300),
                             t_min=0.5 * sol.t)
        if s2.status in SOLVED and np.all(np.isfinite(s2.v)) and s2.t >= 0.5 * sol.t * (1 - 1e-6):
            sol = s2
    v = np.clip(sol.v, 0.0, [1.0] * m + [nu_max] * m)
    return GridMultipliers(v[:m].copy(), v[m:].copy(), sol.t, sol.status, int(omega_hat.size))
