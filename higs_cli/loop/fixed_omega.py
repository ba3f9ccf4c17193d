"""A loop certificate for given integrator frequencies (continuous engine): docs/loop_certificate.md.

The omega_h-free certificate covers every omega_h at once. For one omega_h (or a range) the
continuous hybrid loop has, per combination of modes (channel i in integrator mode, i in I, or in
gain mode, i in G), linear dynamics on xi_S = (x, u_I) with u_G = K_G C_G x:

    x' = (A + B_G K_G C_G) x + B_I u_I,   u_I' = Omega_I C_I x,   u_G' = K_G C_G x'.

V is piecewise quadratic: each channel's sector is split into N sub-sectors u_i in [l/N, (l+1)/N] k_i e_i,
and on the region r (a sub-sector or gain mode per channel) V = xi' P_r xi - sum_{i in G} s_i F_i with
P_r = P + sum_i sum_{l <= r_i} He(h_il n_il') (n_il xi = u_i - (l/N) k_i e_i: V is continuous across every
sub-sector boundary) and F_i = omega_i e_i^2 - k_i e_i de_i/dt, the gain-mode condition (>= 0 in gain mode,
>= 0 where a channel enters it, <= 0 where it leaves: with s >= 0, V never jumps up at a switch). For
every region, with multipliers >= 0,

    dV/dt + sector terms of the sub-sectors + sum_{i in G} g_i F_i  <=  -t |xi_S|^2,
    V - sector terms - sum_{i in G} p_i F_i  >=  t |xi_S|^2.

N = 1, h = 0, s = 0 is the single quadratic; the omega_h-free W is a feasible point of it (its
dissipation term is b = nu omega / k), so this certificate is never weaker in exact arithmetic. omega
enters affinely with the multipliers fixed, so one solution valid at both ends of [omega_lo, omega_hi]
is valid on the segment between them. Every result is re-checked in the plant file's coordinates in 50
digits (:mod:`higs_cli.loop.recheck`), V's pieces rebuilt there exactly continuous. Where this class
fails at a scale, for one channel and at most quartic.MAX_STATES states, the quartic class of
:mod:`higs_cli.loop.quartic` is tried (:func:`check_scale`); each scale records the class that holds.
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


def _mode_rows(A, B, C, k_h, omega, G: tuple[int, ...]):
    """Rows (in xi_S = (x, u_I)) of xi = E xi_S, xi', e, de/dt, d^2e/dt^2 in mode combination G."""
    n, m = A.shape[0], B.shape[1]
    I = [i for i in range(m) if i not in G]
    eye = np.eye(n + len(I))
    X = eye[:n]
    U = {i: eye[n + j] for j, i in enumerate(I)}
    e = C @ X  # rows: e_i in xi_S
    u_rows = np.vstack([(U[i] if i in U else k_h[i] * e[i])[None] for i in range(m)])
    E = np.vstack([X, u_rows])
    xdot = A @ X + B @ u_rows
    edot = C @ xdot
    udot = np.vstack([(omega[i] * e[i] if i in U else k_h[i] * edot[i])[None] for i in range(m)])
    eddot = C @ (A @ xdot + B @ udot)
    return I, U, E, np.vstack([xdot, udot]), e, edot, eddot


def switch_forms(k_h, omega, i, e, edot, eddot):
    """(F_i, dF_i/dt) as symmetric matrices: F_i = omega_i e_i^2 - k_i e_i de_i/dt, the gain-mode
    condition of channel i (>= 0 while it is in gain mode, >= 0 on entry, <= 0 on exit)."""
    F = omega[i] * _sym(e[i], e[i]) - k_h[i] * _sym(e[i], edot[i])
    dF = 2 * omega[i] * _sym(e[i], edot[i]) - k_h[i] * (_sym(edot[i], edot[i]) + _sym(e[i], eddot[i]))
    return F, dF


def _sector_terms(k_h, I, U, e, a, b, c, sector):
    """sum over integrating channels of a (u - lo k e)(hi k e - u) + b e (hi k e - u) + c e (u - lo k e):
    each factor pair is >= 0 where u lies between lo k e and hi k e (the sub-sector [lo, hi])."""
    out = 0
    for i in I:
        lo, hi = sector[i] if sector is not None else (0, 1)
        low, up = U[i] - lo * k_h[i] * e[i], hi * k_h[i] * e[i] - U[i]
        out = out + a[i] * _sym(low, up) + b[i] * _sym(e[i], up)
        if c is not None:
            out = out + c[i] * _sym(e[i], low)
    return out


def decrease_form(A, B, C, k_h, omega, P, G: tuple[int, ...], a, b, g, s=None, c=None, sector=None):
    """The decrease matrix of mode combination G (float arrays or object arrays of mpmath numbers).

    ``a``, ``b``, ``c`` (per channel, used for integrating channels, in their sub-sector ``sector[i]``
    = (lo, hi), default (0, 1)) and ``g`` (gain-mode channels) are the multipliers; ``s`` (per channel,
    >= 0) the mode-dependent piece of V: in mode G, V = xi' P xi - sum_{i in G} s_i F_i. Rows of xi_S."""
    I, U, E, Mdot, e, edot, eddot = _mode_rows(A, B, C, k_h, omega, G)
    H = E.T @ P @ Mdot
    out = H + H.T + _sector_terms(k_h, I, U, e, a, b, c, sector)
    for i in G:
        F, dF = switch_forms(k_h, omega, i, e, edot, eddot)
        out = out + g[i] * F
        if s is not None:
            out = out - s[i] * dF
    return 0.5 * (out + out.T)


def positivity_form(C, k_h, P, a, b):
    """Positivity of V = xi' P xi on the sector (every channel integrating), (x, u) rows."""
    n, m = C.shape[1], C.shape[0]
    eye = np.eye(n + m)
    e = C @ eye[:n]
    U = {i: eye[n + i] for i in range(m)}
    out = P - _sector_terms(k_h, range(m), U, e, a, b, None, None)
    return 0.5 * (out + out.T)


def mode_positivity_form(A, B, C, k_h, omega, P, G: tuple[int, ...], a, b, s, p, c=None, sector=None):
    """Positivity of V in mode combination G on xi_S, where F_i >= 0 for i in G and the integrating
    channels lie in their sub-sectors: E' P E - sector terms - sum_{i in G} (s_i + p_i) F_i (p >= 0)."""
    I, U, E, _Mdot, e, edot, eddot = _mode_rows(A, B, C, k_h, omega, G)
    out = E.T @ P @ E - _sector_terms(k_h, I, U, e, a, b, c, sector)
    for i in G:
        F, _dF = switch_forms(k_h, omega, i, e, edot, eddot)
        out = out - (s[i] + p[i]) * F
    return 0.5 * (out + out.T)


SUBSECTORS = 8  # integrator-mode sector of each channel split at u = (l / N) k e, l = 1..N-1 (m <= 2)


def subsectors(m: int) -> int:
    """How many pieces each channel's sector is split into (fewer for many channels: N^m regions)."""
    return SUBSECTORS if m <= 2 else 1


def regions(m: int, N: int) -> list[tuple[int, ...]]:
    """Every region of the state space: per channel its sub-sector 0..N-1 (integrating) or N (gain mode)."""
    return list(itertools.product(range(N + 1), repeat=m))


def region_P(P, h, C, k_h, r: tuple[int, ...], N: int):
    """V's matrix on region r (rows of xi = (x, u)): P + sum_i sum_{l <= min(r_i, N - 1)}
    He(h_il n_il'), n_il xi = u_i - (l / N) k_i e_i. Across the boundary n_il xi = 0 between pieces l - 1
    and l the difference is 2 (h_il xi)(n_il xi) = 0: V is continuous (gain mode continues piece N - 1)."""
    n, m = C.shape[1], C.shape[0]
    eye = np.eye(n + m)
    e = C @ eye[:n]
    out = P
    for i in range(m):
        for l in range(1, min(r[i], N - 1) + 1):
            nrow = eye[n + i] - (l * k_h[i] / N) * e[i]  # exact in binary for the re-check (l / N times k)
            out = out + 2 * _sym(h[i][l - 1], nrow)
    return out


def _forms(A, B, C, k_h, omegas, P, mult):
    """Every LMI matrix of the certificate: (decrease matrices, positivity matrices)."""
    m = B.shape[1]
    N = subsectors(m)
    h, s = mult["h"], mult["s"]
    dec, pos = [], []
    for om in omegas:
        for ri, r in enumerate(regions(m, N)):
            G = tuple(i for i in range(m) if r[i] == N)
            sector = [(r[i] / N, (r[i] + 1) / N) if r[i] < N else None for i in range(m)]
            Pr = region_P(P, h, C, k_h, r, N)
            a, b, c, g = mult["decrease"][ri]
            dec.append(decrease_form(A, B, C, k_h, om, Pr, G, a, b, g, s, c, sector))
            a, b, c, p = mult["positivity"][ri]
            pos.append(mode_positivity_form(A, B, C, k_h, om, Pr, G, a, b, s, p, c, sector))
    return dec, pos


def _split(v, m: int, nx: int):
    """The variables after P from one vector: h (per channel and boundary), s, then per region the
    decrease multipliers (a, b, c, g) and the positivity ones (a', b', c', p)."""
    N = subsectors(m)
    nr = len(regions(m, N))
    nh = m * (N - 1) * nx
    h = v[:nh].reshape(m, N - 1, nx)
    s = v[nh:nh + m]
    rest = v[nh + m:]
    return {"h": h, "s": s, "decrease": rest[:4 * m * nr].reshape(nr, 4, m),
            "positivity": rest[4 * m * nr:8 * m * nr].reshape(nr, 4, m)}


def _nvars(m: int, nx: int) -> tuple[int, int]:
    """(free variables h, sign-constrained multipliers)."""
    N = subsectors(m)
    return m * (N - 1) * nx, m + 8 * m * len(regions(m, N))


@dataclass(frozen=True)
class FixedSolve:
    P_hat: np.ndarray  # (x^, u) coordinates, normalized time
    mult: dict[str, np.ndarray]  # h (V's pieces), s (V's gain-mode piece), per-region multipliers
    t: float
    status: str
    worst: float  # largest eigenvalue of the decrease matrices (scaled check)
    passed: bool


def solve(data: LoopData, k_h: np.ndarray, omegas: list[np.ndarray]) -> FixedSolve:
    """Maximize t over (P, h, multipliers) with ||P|| <= 1, for every region and every omega in
    ``omegas`` (rad/s per channel; the ends of a range), then check the result in float64."""
    A, B, C, w0 = data.A, data.B, data.C, data.w0
    n, m = data.n, data.m
    nx = n + m
    basis = sym_basis(nx)
    om_hat = [np.asarray(w, float) / w0 for w in omegas]
    nh, nmul = _nvars(m, nx)
    nv = nh + nmul
    zero = np.zeros((nx, nx))

    def unit(j):
        v = np.zeros(nv)
        if j >= 0:
            v[j] = 1.0
        return _split(v, m, nx)

    # every LMI is affine in (P, h, multipliers) (region_P is linear in h): one matrix per variable
    per_var = [_forms(A, B, C, k_h, om_hat, S, unit(-1)) for S in basis]
    per_var += [_forms(A, B, C, k_h, om_hat, zero, unit(j)) for j in range(nv)]
    blocks = []
    for q in range(len(per_var[0][0])):
        F = np.array([-f[0][q] for f in per_var])
        blocks.append(LMIBlock(np.zeros(F.shape[1:]), F))
    for q in range(len(per_var[0][1])):
        F = np.array([f[1][q] for f in per_var])
        blocks.append(LMIBlock(np.zeros(F.shape[1:]), F))
    Fb = [-S for S in basis] + [zero] * nv
    blocks.append(LMIBlock(np.eye(nx), np.array(Fb), with_t=False))
    nb = basis.shape[0]
    lower = np.concatenate([np.full(nb + nh, -np.inf), np.zeros(nmul)])
    upper = np.full(nb + nv, np.inf)
    sol = maximize_margin(blocks, lower, upper, t_max=1.0)
    P = np.einsum("k,kij->ij", sol.v[:nb], basis)
    P = 0.5 * (P + P.T)
    v = sol.v[nb:].copy()
    v[nh:] = np.clip(v[nh:], 0.0, None)
    mult = _split(v, m, nx)
    dec, pos = _forms(A, B, C, k_h, om_hat, P, mult)
    worst_d = max(float(np.linalg.eigvalsh(M)[-1]) for M in dec)
    tol_d = max(100.0 * M.shape[0] * _EPS * float(np.linalg.norm(M) + np.linalg.norm(P)) for M in dec)
    pmin = min(float(np.linalg.eigvalsh(M)[0]) / (100.0 * M.shape[0] * _EPS * float(np.linalg.norm(M)))
               for M in pos)
    passed = worst_d < -tol_d and pmin > 1.0
    return FixedSolve(P, mult, sol.t, str(sol.status), worst_d, bool(passed))


def plant_coordinates(data: LoopData, k_h: np.ndarray, omegas: list[np.ndarray], fs: FixedSolve):
    """(P in the plant's (x, u) and real time, the re-check there: decrease max over regions and
    omegas, positivity min) in 50 digits, diagonally scaled (:mod:`higs_cli.loop.recheck`).

    xi_hat = S xi, so P = S' P_hat S and h = S' h_hat; the boundary rows n are rebuilt from the plant's
    C (n_hat S = n), so V stays exactly continuous in the re-check. In normalized time tau = w0 t the
    decrease form is dV/dtau + sector terms + g F_hat - s dF_hat/dtau with F_hat = F / w0; times w0 it is
    the real-time form with sector multipliers w0 (a, b, c), the same g, s / w0 (V's piece
    s F_hat = (s / w0) F) and p / w0."""
    import mpmath as mp

    from higs_cli.loop import recheck

    n, m = data.n, data.m
    S = np.eye(n + m)
    S[:n, :n] = data.Tinv
    P = S.T @ fs.P_hat @ S
    P = 0.5 * (P + P.T)
    ss = data.ss
    mu = fs.mult
    dec_m = np.array(mu["decrease"], float, copy=True)
    dec_m[:, :3, :] *= data.w0
    pos_m = np.array(mu["positivity"], float, copy=True)
    pos_m[:, 3, :] /= data.w0
    h = np.einsum("ji,clj->cli", S, np.asarray(mu["h"], float))
    dmax, pmin, prec = -np.inf, np.inf, "float64 after 50-digit assembly"
    with mp.workdps(recheck.DPS):
        A, B, C, Pm = recheck._mp(ss.A), recheck._mp(ss.B), recheck._mp(ss.C), recheck._mp(P)
        mm = {"h": recheck._mp(h), "s": recheck._mp(np.asarray(mu["s"], float) / data.w0),
              "decrease": recheck._mp(dec_m), "positivity": recheck._mp(pos_m)}
        dec, pos = _forms(A, B, C, recheck._mp(k_h), [recheck._mp(om) for om in omegas], Pm, mm)
        for M in dec:
            v, f64 = recheck._extreme(M, True)
            dmax = max(dmax, v)
            prec = prec if f64 else "50 digits"
        for M in pos:
            v, f64 = recheck._extreme(M, False)
            pmin = min(pmin, v)
            prec = prec if f64 else "50 digits"
        Pmin, _ = recheck._extreme(0.5 * (Pm + Pm.T), False)
    return (P, h, np.asarray(mu["s"], float) / data.w0), recheck.PlantCheck(dmax, pmin, Pmin, prec)


@dataclass(frozen=True)
class FixedOmegaCertificate:
    """``loop.fixed_omega_h``: the certificate for the given omega_h (or range), beside the omega_h-free one."""

    verdict: str  # certified / undecided / not_certified
    omega_h_lo: tuple[float, ...]
    omega_h_hi: tuple[float, ...]
    scales_certified: tuple[float, ...]  # scales of K_h with a certificate (no claim between them)
    scales_checked: tuple[float, ...]
    plant_check: Any  # recheck.PlantCheck at c = 1, or None
    P: np.ndarray | None  # V's matrix on the first piece of the sector, plant coordinates (x, u); None if quartic
    reason: str
    h: np.ndarray | None = None  # (m, N - 1, n + m): V's pieces, region_P
    s: np.ndarray | None = None  # (m,): V's gain-mode piece (real time)
    k_h_used: tuple[float, ...] = ()  # the K_h the published V is for (scale 1)
    scale_classes: tuple[str, ...] = ()  # per certified scale: CLASS_PWQ or CLASS_QUARTIC
    quartic_V: Any = None  # quartic.QuarticV at scale 1 when only the quartic class holds there

    @property
    def largest_certified_scale(self) -> float | None:
        return max(self.scales_certified) if self.scales_certified else None

    def lyapunov(self, ss, omega, x: np.ndarray, u: np.ndarray, gain: np.ndarray) -> np.ndarray:
        """V along samples (rows of x, u; ``gain`` True where a channel is in gain mode) for the
        certificate at K_h and one ``omega`` (rad/s per channel) in its range."""
        k, om = np.asarray(self.k_h_used, float), np.asarray(omega, float)
        if self.quartic_V is not None:
            from higs_cli.loop import quartic

            return quartic.lyapunov_value(ss.A, ss.B, ss.C, float(k[0]), float(om[0]), self.quartic_V, x, u, gain)
        assert self.P is not None and self.h is not None and self.s is not None
        return lyapunov_value(ss.A, ss.B, ss.C, k, om, self.P, self.h, self.s, x, u, gain)

    def to_dict(self) -> dict[str, Any]:
        return {"verdict": self.verdict, "omega_h_rad_s": [list(self.omega_h_lo), list(self.omega_h_hi)],
                "gain_range": {"largest_certified_scale": self.largest_certified_scale,
                               "scales_certified": list(self.scales_certified),
                               "certificate_class": list(self.scale_classes),
                               "scales_checked": list(self.scales_checked),
                               "note": "scales actually checked; no claim between them (no interval proof "
                                       "for a fixed omega_h)"},
                "plant_coordinates": None if self.plant_check is None else self.plant_check.to_dict(),
                "reason": self.reason}


def lyapunov_value(A, B, C, k_h, omega, P, h, s, x, u, gain) -> np.ndarray:
    """The piecewise-quadratic V at samples: per channel its piece (gain mode, or the sub-sector of
    u_i / (k_i e_i) while integrating), V = xi' P_r xi - sum_{i in gain mode} s_i F_i (plant coordinates)."""
    x, u, gain = np.atleast_2d(x), np.atleast_2d(u), np.atleast_2d(gain).astype(bool)
    m = B.shape[1]
    N = h.shape[1] + 1
    out = np.empty(x.shape[0])
    for q in range(x.shape[0]):
        e = C @ x[q]
        ratio = np.divide(u[q], k_h * e, out=np.zeros(m), where=e != 0)
        r = tuple(N if gain[q, i] else int(min(max(np.floor(N * ratio[i]), 0), N - 1)) for i in range(m))
        xi = np.concatenate([x[q], u[q]])
        v = xi @ region_P(P, list(h), C, k_h, r, N) @ xi
        edot = C @ (A @ x[q] + B @ u[q])
        out[q] = v - sum(s[i] * (omega[i] * e[i] ** 2 - k_h[i] * e[i] * edot[i]) for i in range(m) if gain[q, i])
    return out


REFINE = 5  # bisection steps above the largest certified scale (points checked; no claim between them)
CLASS_PWQ, CLASS_QUARTIC = "piecewise_quadratic", "quartic"


def solve_and_check(data: LoopData, k_h: np.ndarray, omegas: list[np.ndarray]):
    """(FixedSolve, V's pieces (P, h, s) in plant coordinates or None, their PlantCheck or None) for one gain."""
    fs = solve(data, k_h, omegas)
    if not fs.passed:
        return fs, None, None
    V, pc = plant_coordinates(data, k_h, omegas, fs)
    return fs, V, pc


@dataclass(frozen=True)
class ScaleResult:
    """The outcome at one gain: which class holds (or None), its V in plant coordinates, its PlantCheck."""

    cls: str | None
    V: Any
    check: Any  # the deciding PlantCheck: the class that holds, else the last one that got a re-check
    fs: FixedSolve


def check_scale(data: LoopData, k_h: np.ndarray, omegas: list[np.ndarray]) -> ScaleResult:
    """The piecewise-quadratic certificate; where it fails, for one channel and few states, the quartic one
    (:mod:`higs_cli.loop.quartic`). Each passes only through its own re-check in the plant's coordinates."""
    from higs_cli.loop import quartic

    fs, V, pc = solve_and_check(data, k_h, omegas)
    if pc is not None and pc.passed:
        return ScaleResult(CLASS_PWQ, V, pc, fs)
    _qs, qV, qpc = quartic.solve_and_check(data, k_h, omegas)
    if qpc is not None and qpc.passed:
        return ScaleResult(CLASS_QUARTIC, qV, qpc, fs)
    return ScaleResult(None, None, qpc if qpc is not None else pc, fs)


def certify_fixed_omega(data: LoopData, k_h: np.ndarray, omega_lo: np.ndarray, omega_hi: np.ndarray,
                        scales: tuple[float, ...] = ()) -> FixedOmegaCertificate:
    """The fixed-omega_h certificate at K_h, and at the extra ``scales`` of K_h (reported as checked)."""
    omega_lo, omega_hi = np.asarray(omega_lo, float), np.asarray(omega_hi, float)
    omegas = [omega_lo] if np.array_equal(omega_lo, omega_hi) else [omega_lo, omega_hi]
    if not data.hurwitz:
        return FixedOmegaCertificate(LoopVerdict.NOT_CERTIFIED, tuple(omega_lo), tuple(omega_hi), (), (1.0,), None, None,
                                     "A is not Hurwitz: at u = 0 no quadratic V decreases")
    r1 = check_scale(data, k_h, omegas)
    ok = r1.cls is not None
    certified: dict[float, str] = {1.0: r1.cls} if ok else {}
    checked = [1.0]

    def test(c: float) -> None:
        checked.append(float(c))
        r = check_scale(data, c * k_h, omegas)
        if r.cls is not None:
            certified[float(c)] = r.cls

    for c in scales:
        if c != 1.0:
            test(c)
    for _ in range(REFINE if certified else 0):  # between the largest certified and the next refused scale
        top = max(certified)
        above = [c for c in checked if c > top]
        if not above:
            break
        test(0.5 * (top + min(above)))
    pc = r1.check
    if ok:
        verdict, reason = LoopVerdict.CERTIFIED, ""
    elif pc is not None:
        verdict = LoopVerdict.UNDECIDED
        reason = ("a certificate passes in the scaled modal coordinates but fails its re-check in the plant's "
                  f"coordinates (decrease max eig {pc.decrease_max_eig:.3g}, positivity min eig "
                  f"{pc.positivity_min_eig:.3g})")
    else:
        verdict = LoopVerdict.NOT_CERTIFIED
        reason = (f"no (P, multipliers) found whose LMIs clear their round-off level (largest decrease eigenvalue "
                  f"{r1.fs.worst:.3g}; solver status {r1.fs.status}, not trusted), nor a quartic V")
    P, h, s_g = r1.V if r1.cls == CLASS_PWQ else (None, None, None)
    order = sorted(certified)
    return FixedOmegaCertificate(verdict, tuple(omega_lo), tuple(omega_hi), tuple(order), tuple(sorted(checked)),
                                 pc, P, reason, h, s_g, tuple(map(float, k_h)), tuple(certified[c] for c in order),
                                 r1.V if r1.cls == CLASS_QUARTIC else None)
