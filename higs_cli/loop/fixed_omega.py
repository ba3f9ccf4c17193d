"""A loop certificate for given integrator frequencies (continuous engine): docs/loop_certificate.md.

The omega_h-free certificate covers every omega_h at once. For one omega_h (or a range) the
continuous hybrid loop has, per combination of modes (channel i in integrator mode, i in I, or in
gain mode, i in G), linear dynamics on xi_S = (x, u_I) with u_G = K_G C_G x:

    x' = (A + B_G K_G C_G) x + B_I u_I,   u_I' = Omega_I C_I x,   u_G' = K_G C_G x'.

A quadratic V(x, u) = (x, u)' P (x, u) (one P; in gain mode it is evaluated at u_G = K_G e_G, so V is
continuous across every switch) decreases along every solution when, for every mode combination,

    He(E_S' P M_S) + sum_{i in I} (a_i u_i (k_i e_i - u_i) + b_i e_i (k_i e_i - u_i))
                   + sum_{i in G} g_i e_i (omega_i e_i - k_i de_i/dt)  <=  -t I      (a, b, g >= 0)

(xi = E_S xi_S, xi' = M_S xi_S): in integrator mode (e, u) lies in the sector, where
u (k e - u) >= 0 and e (k e - u) >= 0; a HIGS is in gain mode only when integrating would leave the
sector, omega e^2 >= k e de/dt. Positivity: P - sum_i (a'_i u_i (k_i e_i - u_i) + b'_i e_i (k_i e_i - u_i))
>= t I. omega enters affinely with the multipliers fixed, so one (P, multipliers) valid at both ends
of [omega_lo, omega_hi] is valid on the whole range. The omega_h-free W is a feasible point
(its dissipation term is b = nu omega / k), so this certificate is never weaker in exact arithmetic.
Every result is re-checked in the plant file's coordinates in 50 digits (:mod:`higs_cli.loop.recheck`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from higs_cli.loop.lyapunov import sym_basis
from higs_cli.loop.problem import LoopData
from higs_cli.loop.sdp import LMIBlock, maximize_margin
from higs_cli.verdicts import LoopVerdict

_EPS = np.finfo(float).eps


def _sym(f, g):
    M = np.outer(f, g)
    return 0.5 * (M + M.T)


def combos(m: int) -> list[tuple[int, ...]]:
    """Every set G of channels in gain mode (the others integrate)."""
    return [G for r in range(m + 1) for G in itertools.combinations(range(m), r)]


def decrease_form(A, B, C, k_h, omega, P, G: tuple[int, ...], a, b, g):
    """The decrease matrix of mode combination G (float arrays or object arrays of mpmath numbers).

    ``a``, ``b`` (per channel, used for integrating channels) and ``g`` (gain-mode channels) are the
    multipliers; rows of xi_S = (x, u_I)."""
    n, m = A.shape[0], B.shape[1]
    I = [i for i in range(m) if i not in G]
    ns = n + len(I)
    eye = np.eye(ns)
    X = eye[:n]
    U = {i: eye[n + j] for j, i in enumerate(I)}
    e = C @ X  # rows: e_i in xi_S
    u_rows = [U[i] if i in U else k_h[i] * e[i] for i in range(m)]
    E = np.vstack([X] + [u_rows[i][None] for i in range(m)])  # xi = E xi_S
    xdot = A @ X + B @ np.vstack([u_rows[i][None] for i in range(m)])
    edot = C @ xdot
    udot = [omega[i] * e[i] if i in U else k_h[i] * edot[i] for i in range(m)]
    Mdot = np.vstack([xdot] + [udot[i][None] for i in range(m)])
    H = E.T @ P @ Mdot
    out = H + H.T
    for i in I:
        out = out + a[i] * _sym(U[i], k_h[i] * e[i] - U[i]) + b[i] * _sym(e[i], k_h[i] * e[i] - U[i])
    for i in G:
        out = out + g[i] * _sym(e[i], omega[i] * e[i] - k_h[i] * edot[i])
    return 0.5 * (out + out.T)


def positivity_form(C, k_h, P, a, b):
    n, m = C.shape[1], C.shape[0]
    eye = np.eye(n + m)
    e = C @ eye[:n]
    out = P
    for i in range(m):
        u = eye[n + i]
        out = out - a[i] * _sym(u, k_h[i] * e[i] - u) - b[i] * _sym(e[i], k_h[i] * e[i] - u)
    return 0.5 * (out + out.T)


@dataclass(frozen=True)
class FixedSolve:
    P_hat: np.ndarray  # (x^, u) coordinates, normalized time
    mult: dict[str, np.ndarray]  # a, b, g (per combination), a_p, b_p
    t: float
    status: str
    worst: float  # largest eigenvalue of the decrease matrices / smallest of positivity (scaled check)
    passed: bool


def solve(data: LoopData, k_h: np.ndarray, omegas: list[np.ndarray]) -> FixedSolve:
    """Maximize t over (P, multipliers) with ||P|| <= 1, for every combination and every omega in
    ``omegas`` (rad/s per channel; the ends of a range), then check the result in float64."""
    A, B, C, w0 = data.A, data.B, data.C, data.w0
    n, m = data.n, data.m
    nx = n + m
    basis = sym_basis(nx)
    cs = combos(m)
    om_hat = [np.asarray(w, float) / w0 for w in omegas]
    nmul = 3 * m * len(cs) + 2 * m  # a, b, g per combination; a', b'
    zero_m = np.zeros(m)

    def mult_split(v):
        per = v[:3 * m * len(cs)].reshape(len(cs), 3, m)
        return per, v[3 * m * len(cs):3 * m * len(cs) + m], v[3 * m * len(cs) + m:]

    blocks = []
    for om in om_hat:
        for ci, G in enumerate(cs):
            F = [-decrease_form(A, B, C, k_h, om, S, G, zero_m, zero_m, zero_m) for S in basis]
            for j in range(nmul):
                v = np.zeros(nmul)
                v[j] = 1.0
                per, _ap, _bp = mult_split(v)
                F.append(-decrease_form(A, B, C, k_h, om, np.zeros((nx, nx)), G, *per[ci]))
            ns = F[0].shape[0]
            blocks.append(LMIBlock(np.zeros((ns, ns)), np.array(F)))
    Fp = [positivity_form(C, k_h, S, zero_m, zero_m) for S in basis]
    for j in range(nmul):
        v = np.zeros(nmul)
        v[j] = 1.0
        _per, ap, bp = mult_split(v)
        Fp.append(positivity_form(C, k_h, np.zeros((nx, nx)), ap, bp))
    blocks.append(LMIBlock(np.zeros((nx, nx)), np.array(Fp)))
    Fb = [-S for S in basis] + [np.zeros((nx, nx))] * nmul
    blocks.append(LMIBlock(np.eye(nx), np.array(Fb), with_t=False))
    nb = basis.shape[0]
    lower = np.concatenate([np.full(nb, -np.inf), np.zeros(nmul)])
    upper = np.full(nb + nmul, np.inf)
    sol = maximize_margin(blocks, lower, upper, t_max=1.0)
    P = np.einsum("k,kij->ij", sol.v[:nb], basis)
    P = 0.5 * (P + P.T)
    per, ap, bp = mult_split(np.clip(sol.v[nb:], 0.0, None))
    worst_d, tol_d = -np.inf, 0.0
    for om in om_hat:
        for ci, G in enumerate(cs):
            M = decrease_form(A, B, C, k_h, om, P, G, *per[ci])
            worst_d = max(worst_d, float(np.linalg.eigvalsh(M)[-1]))
            tol_d = max(tol_d, 100.0 * M.shape[0] * _EPS * float(np.linalg.norm(M) + np.linalg.norm(P)))
    Mp = positivity_form(C, k_h, P, ap, bp)
    pmin = float(np.linalg.eigvalsh(Mp)[0])
    passed = worst_d < -tol_d and pmin > 100.0 * nx * _EPS * float(np.linalg.norm(Mp))
    return FixedSolve(P, {"per_combination": per, "a_p": ap, "b_p": bp}, sol.t, str(sol.status),
                      worst_d, bool(passed))


def plant_coordinates(data: LoopData, k_h: np.ndarray, omegas: list[np.ndarray], fs: FixedSolve):
    """(P in the plant's (x, u) and real time, the re-check there: decrease max over combinations and
    omegas, positivity min) in 50 digits, diagonally scaled (:mod:`higs_cli.loop.recheck`).

    In normalized time tau = w0 t the decrease form is dV/dtau + (a, b) sector terms + g e (omega e -
    k de/dt) / w0; times w0 it is the real-time form with sector multipliers w0 (a, b) and the same g."""
    import mpmath as mp

    from higs_cli.loop import recheck

    n, m = data.n, data.m
    S = np.eye(n + m)
    S[:n, :n] = data.Tinv
    P = S.T @ fs.P_hat @ S
    P = 0.5 * (P + P.T)
    ss = data.ss
    per = np.array(fs.mult["per_combination"], float, copy=True)
    per[:, :2, :] *= data.w0
    dmax, prec = -np.inf, "float64 after 50-digit assembly"
    with mp.workdps(recheck.DPS):
        A, B, C, Pm = recheck._mp(ss.A), recheck._mp(ss.B), recheck._mp(ss.C), recheck._mp(P)
        kk = recheck._mp(k_h)
        for om in omegas:
            omm = recheck._mp(om)
            for ci, G in enumerate(combos(m)):
                M = decrease_form(A, B, C, kk, omm, Pm, G, *(recheck._mp(v) for v in per[ci]))
                v, f64 = recheck._extreme(M, True)
                dmax = max(dmax, v)
                prec = prec if f64 else "50 digits"
        Mp = positivity_form(C, kk, Pm, recheck._mp(fs.mult["a_p"]), recheck._mp(fs.mult["b_p"]))
        pmin, f64 = recheck._extreme(Mp, False)
        prec = prec if f64 else "50 digits"
        Pmin, _ = recheck._extreme(0.5 * (Pm + Pm.T), False)
    return P, recheck.PlantCheck(dmax, pmin, Pmin, prec)


@dataclass(frozen=True)
class FixedOmegaCertificate:
    """``loop.fixed_omega_h``: the certificate for the given omega_h (or range), beside the omega_h-free one."""

    verdict: str  # certified / undecided / not_certified
    omega_h_lo: tuple[float, ...]
    omega_h_hi: tuple[float, ...]
    scales_certified: tuple[float, ...]  # scales of K_h with a certificate (no claim between them)
    scales_checked: tuple[float, ...]
    plant_check: Any  # recheck.PlantCheck at c = 1, or None
    P: np.ndarray | None
    reason: str

    @property
    def largest_certified_scale(self) -> float | None:
        return max(self.scales_certified) if self.scales_certified else None

    def to_dict(self) -> dict[str, Any]:
        return {"verdict": self.verdict, "omega_h_rad_s": [list(self.omega_h_lo), list(self.omega_h_hi)],
                "gain_range": {"largest_certified_scale": self.largest_certified_scale,
                               "scales_certified": list(self.scales_certified),
                               "scales_checked": list(self.scales_checked),
                               "note": "scales actually checked; no claim between them (no interval proof "
                                       "for a fixed omega_h)"},
                "plant_coordinates": None if self.plant_check is None else self.plant_check.to_dict(),
                "reason": self.reason}


REFINE = 5  # bisection steps above the largest certified scale (points checked; no claim between them)


def solve_and_check(data: LoopData, k_h: np.ndarray, omegas: list[np.ndarray]):
    """(FixedSolve, P in plant coordinates or None, its PlantCheck or None) for one gain."""
    fs = solve(data, k_h, omegas)
    if not fs.passed:
        return fs, None, None
    P, pc = plant_coordinates(data, k_h, omegas, fs)
    return fs, P, pc


def certify_fixed_omega(data: LoopData, k_h: np.ndarray, omega_lo: np.ndarray, omega_hi: np.ndarray,
                        scales: tuple[float, ...] = ()) -> FixedOmegaCertificate:
    """The fixed-omega_h certificate at K_h, and at the extra ``scales`` of K_h (reported as checked)."""
    omega_lo, omega_hi = np.asarray(omega_lo, float), np.asarray(omega_hi, float)
    omegas = [omega_lo] if np.array_equal(omega_lo, omega_hi) else [omega_lo, omega_hi]
    if not data.hurwitz:
        return FixedOmegaCertificate(LoopVerdict.NOT_CERTIFIED, tuple(omega_lo), tuple(omega_hi), (), (1.0,), None, None,
                                     "A is not Hurwitz: at u = 0 no quadratic V decreases")
    fs, P, pc = solve_and_check(data, k_h, omegas)
    ok = pc is not None and pc.passed
    certified, checked = [1.0] if ok else [], [1.0]
    def test(s: float) -> None:
        checked.append(float(s))
        _f, _P, pcs = solve_and_check(data, s * k_h, omegas)
        if pcs is not None and pcs.passed:
            certified.append(float(s))

    for s in scales:
        if s != 1.0:
            test(s)
    for _ in range(REFINE if certified else 0):  # between the largest certified and the next refused scale
        top = max(certified)
        above = [s for s in checked if s > top]
        if not above:
            break
        test(0.5 * (top + min(above)))
    if ok:
        verdict, reason = LoopVerdict.CERTIFIED, ""
    elif pc is not None:
        verdict = LoopVerdict.UNDECIDED
        reason = ("the piecewise-quadratic certificate passes in the scaled modal coordinates but fails its re-check "
                  f"in the plant's coordinates (decrease max eig {pc.decrease_max_eig:.3g}, positivity min eig "
                  f"{pc.positivity_min_eig:.3g})")
    else:
        verdict = LoopVerdict.NOT_CERTIFIED
        reason = (f"no (P, multipliers) found whose LMIs clear their round-off level (largest decrease eigenvalue "
                  f"{fs.worst:.3g}; solver status {fs.status}, not trusted)")
    return FixedOmegaCertificate(verdict, tuple(omega_lo), tuple(omega_hi), tuple(sorted(certified)), tuple(sorted(checked)),
                                 pc, P if ok else None, reason)
