"""A quartic Lyapunov certificate for a given omega_h (one HIGS channel, continuous engine).

The piecewise-quadratic certificate of :mod:`higs_cli.loop.fixed_omega` can lower V at the entry into
gain mode only by ``s F`` (docs/loop_certificate_proof.md, section 5). A quartic form can do more:

    V_I(xi) = m(xi)' Q m(xi)                        integrator mode, xi = (x, u), m the degree-2 monomials,
    V_G(x)  = V_I(x, k C x) - F(x) sigma_J(x)       gain mode, F = omega e^2 - k e de/dt, sigma_J >= 0 quadratic.

``F sigma_J`` is >= 0 where gain mode can be entered (F >= 0) and 0 wherever it is left (F = 0, which
holds at e = 0 and at omega e = k de/dt), so V never rises at a switch. Decrease and positivity on each
mode's region are sums of squares after the S-procedure with products (sector factor) x (PSD quadratic):

    -dV_I/dt - sum_i c_i(xi) sigma_i(xi) = m' G m,   G >= t I    (c_i: u (k e - u), e (k e - u), e u >= 0),

likewise for V_I >= 0 and for V_G with F. ``m' (t I) m >= t |xi|^4 / 2``, so V decreases exponentially.
Every LMI is affine in (Q, sigma, the Gram freedom), and affine in omega once those are fixed: a
solution valid at both ends of [omega_lo, omega_hi] is valid between them. The result is re-checked
in the plant file's coordinates in 50 digits (:func:`plant_check`): the forms are rebuilt from the
plant's A, B, C and the published (Q, sigma), the solver's Gram matrices are moved there and
projected exactly onto the rebuilt forms' coefficients, and their smallest eigenvalue must be > 0.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass

import numpy as np

from higs_cli.loop.lyapunov import sym_basis
from higs_cli.loop.problem import LoopData
from higs_cli.loop.sdp import LMIBlock, maximize_margin

BLOCKS = ("decrease_integrator", "positivity_integrator", "decrease_gain", "positivity_gain")
N_SECTOR = 3  # sector factors c_i in integrator mode
MAX_STATES = 6  # m(xi) has (n + 1)(n + 2) / 2 entries: 28 at n = 6, one SDP of ~1200 variables per scale


def _sym(f, g):
    M = np.outer(f, g)
    return 0.5 * (M + M.T)


@functools.lru_cache(maxsize=8)
def monomials(nv: int) -> tuple[tuple[int, int], ...]:
    """The degree-2 monomials xi_a xi_b, a <= b, in a fixed order."""
    return tuple(itertools.combinations_with_replacement(range(nv), 2))


@functools.lru_cache(maxsize=8)
def _groups(nv: int) -> tuple[tuple[tuple[int, int], ...], ...]:
    """Per quartic monomial, the Gram entries (i <= j) whose product m_i m_j is that monomial."""
    mons = monomials(nv)
    out: dict[tuple[int, ...], list[tuple[int, int]]] = {}
    for i, a in enumerate(mons):
        for j in range(i, len(mons)):
            out.setdefault(tuple(sorted(a + mons[j])), []).append((i, j))
    return tuple(tuple(v) for v in out.values())


def coefficients(G) -> list:
    """The quartic form m' G m as its coefficients (one per quartic monomial, the order of _groups)."""
    nv = int(round((np.sqrt(8 * G.shape[0] + 1) - 1) / 2))
    return [sum((G[i, j] if i == j else G[i, j] + G[j, i]) for i, j in grp) for grp in _groups(nv)]


@functools.lru_cache(maxsize=8)
def zero_forms(nv: int) -> np.ndarray:
    """A basis of the symmetric G with m' G m = 0 (differences of Gram entries of one monomial; exact)."""
    nm = len(monomials(nv))
    out = []
    for grp in _groups(nv):
        i0, j0 = grp[0]
        for i, j in grp[1:]:
            Z = np.zeros((nm, nm))
            Z[i, j] = Z[j, i] = 0.5 if i != j else 1.0
            Z[i0, j0] -= 0.5 if i0 != j0 else 1.0
            if i0 != j0:
                Z[j0, i0] -= 0.5
            out.append(Z)
    return np.array(out).reshape(-1, nm, nm)


def _zeros(like, shape):
    return np.zeros(shape, object) if np.asarray(like).dtype == object else np.zeros(shape)



def derivative(M) -> np.ndarray:
    """L with d/dt m(xi) = L m(xi) along xi' = M xi (then d/dt m' Q m = m' (Q L + L' Q) m)."""
    nv = M.shape[0]
    mons = monomials(nv)
    idx = {p: i for i, p in enumerate(mons)}
    L = _zeros(M, (len(mons), len(mons)))
    for i, (a, b) in enumerate(mons):
        for c in range(nv):
            L[i, idx[tuple(sorted((c, b)))]] += M[a, c]
            L[i, idx[tuple(sorted((a, c)))]] += M[b, c]
    return L


def substitution(E) -> np.ndarray:
    """T with m(E y) = T m(y) (E: rows of xi in y)."""
    nv, ny = E.shape
    my = monomials(ny)
    idx = {p: i for i, p in enumerate(my)}
    T = _zeros(E, (len(monomials(nv)), len(my)))
    for i, (a, b) in enumerate(monomials(nv)):
        for c in range(ny):
            for d in range(ny):
                T[i, idx[tuple(sorted((c, d)))]] += E[a, c] * E[b, d]
    return T


def _coef_vec(Cq) -> np.ndarray:
    """xi' Cq xi = sum over monomials of these coefficients times m(xi) (Cq symmetric; float or mpmath)."""
    return np.array([Cq[a, b] * (1 if a == b else 2) for a, b in monomials(Cq.shape[0])])


def product(Cq, S) -> np.ndarray:
    """A Gram matrix of (xi' Cq xi)(xi' S xi) (linear in S; Cq and S symmetric)."""
    c, s = _coef_vec(Cq), _coef_vec(S)
    return 0.5 * (np.outer(c, s) + np.outer(s, c))


def gain_rows(A, B, C, k, omega):
    """(E with xi = E x in gain mode, A + B k C, the form F = omega e^2 - k e de/dt in x)."""
    E = np.vstack([np.eye(A.shape[0]), k * C])
    Ag = A + k * (B @ C)
    e, ed = C[0], (C @ Ag)[0]
    return E, Ag, omega * _sym(e, e) - k * _sym(e, ed)


def sector_forms(C, k):
    """The integrator-mode factors c_i(xi) >= 0 on the sector (rows of xi = (x, u)): u (k e - u), e (k e - u), e u."""
    n = C.shape[1]
    e = np.concatenate([C[0], [0 * C[0, 0]]])
    u = np.eye(n + 1)[n]
    return [2 * _sym(u, k * e - u), 2 * _sym(e, k * e - u), 2 * _sym(e, u)]


@dataclass(frozen=True)
class Dynamics:
    """What the forms need of the loop at one (k, omega): monomial derivatives in both modes, the
    gain-mode substitution, the sector factors and F."""

    LI: np.ndarray
    LG: np.ndarray
    T: np.ndarray
    sector: list
    F: np.ndarray


def dynamics(A, B, C, k, omega) -> Dynamics:
    """:class:`Dynamics` of x' = A x + B u with u' = omega e (integrator) or u = k e (gain); float or mpmath."""
    MI = np.vstack([np.hstack([A, B]), np.hstack([omega * C, 0 * B[:1, :1]])])
    E, Ag, F = gain_rows(A, B, C, k, omega)
    return Dynamics(derivative(MI), derivative(Ag), substitution(E), sector_forms(C, k), F)


def forms(dy: Dynamics, Q, sig: dict) -> list:
    """The four Gram targets (BLOCKS order) whose quartic forms must be sums of squares (plus t I):
    ``sig`` has 'dI', 'pI' (lists of N_SECTOR PSD forms in xi), 'J', 'dG', 'pG' (PSD forms in x)."""
    decI = -(Q @ dy.LI + dy.LI.T @ Q) - sum(product(c, s) for c, s in zip(dy.sector, sig["dI"]))
    posI = Q - sum(product(c, s) for c, s in zip(dy.sector, sig["pI"]))
    XG = dy.T.T @ Q @ dy.T - product(dy.F, sig["J"])
    decG = -(XG @ dy.LG + dy.LG.T @ XG) - product(dy.F, sig["dG"])
    posG = XG - product(dy.F, sig["pG"])
    return [decI, posI, decG, posG]


def _layout(n: int, n_omega: int):
    """(Size of m(xi), the multipliers (name, index, size), the zero forms per Gram block and omega end)."""
    nmI = len(monomials(n + 1))
    sig = [("dI", i, n + 1) for i in range(N_SECTOR)] + [("pI", i, n + 1) for i in range(N_SECTOR)] + \
          [("J", 0, n), ("dG", 0, n), ("pG", 0, n)]
    zI, zG = zero_forms(n + 1), zero_forms(n)
    zeros = [zI, zI, zG, zG] * n_omega
    return nmI, sig, zeros


def _unpack(v, n, n_omega):
    nmI, sig_l, zeros = _layout(n, n_omega)
    bQ = sym_basis(nmI)
    pos = bQ.shape[0]
    Q = np.einsum("k,kij->ij", v[:pos], bQ)
    sig: dict = {"dI": [], "pI": []}
    for name, _i, size in sig_l:
        b = sym_basis(size)
        S = np.einsum("k,kij->ij", v[pos:pos + b.shape[0]], b)
        pos += b.shape[0]
        if name in ("dI", "pI"):
            sig[name].append(S)
        else:
            sig[name] = S
    lam = []
    for Z in zeros:
        lam.append(v[pos:pos + Z.shape[0]])
        pos += Z.shape[0]
    return Q, sig, lam


def _product_stack(c, Sb):
    """product(Cq, S) for a stack Sb of S (c: the monomial coefficients of Cq)."""
    mons = monomials(Sb.shape[-1])
    sv = np.stack([Sb[:, a, b] * (1 if a == b else 2) for a, b in mons], axis=-1)
    return 0.5 * (c[None, :, None] * sv[:, None, :] + sv[:, :, None] * c[None, None, :])


def _per_variable(dy: Dynamics, bQ, sig_l) -> list[np.ndarray]:
    """The four forms (BLOCKS order) for each variable of (Q, sigma), stacked: (n_lin, size, size) each."""
    nmI, nmG = dy.LI.shape[0], dy.LG.shape[0]

    def hel(X, L):  # X L + L' X, for a stack X
        return X @ L + L.T @ X

    XQ = dy.T.T @ bQ @ dy.T
    parts = [[-hel(bQ, dy.LI)], [bQ], [-hel(XQ, dy.LG)], [XQ]]
    cs = [_coef_vec(c) for c in dy.sector]
    cF = _coef_vec(dy.F)
    for name, i, size in sig_l:
        Sb = sym_basis(size)
        zI, zG = np.zeros((Sb.shape[0], nmI, nmI)), np.zeros((Sb.shape[0], nmG, nmG))
        out = [zI, zI, zG, zG]
        if name == "dI":
            out = [-_product_stack(cs[i], Sb), zI, zG, zG]
        elif name == "pI":
            out = [zI, -_product_stack(cs[i], Sb), zG, zG]
        elif name == "J":
            PJ = _product_stack(cF, Sb)
            out = [zI, zI, hel(PJ, dy.LG), -PJ]
        elif name == "dG":
            out = [zI, zI, -_product_stack(cF, Sb), zG]
        else:
            out = [zI, zI, zG, -_product_stack(cF, Sb)]
        for q in range(4):
            parts[q].append(out[q])
    return [np.concatenate(p_, axis=0) for p_ in parts]


@dataclass(frozen=True)
class QuarticSolve:
    Q: np.ndarray  # modal scaled coordinates, normalized time
    sig: dict
    grams: list  # per omega end, the four Gram matrices (without t I)
    t: float
    status: str


def solve(data: LoopData, k_h: np.ndarray, omegas: list[np.ndarray]) -> QuarticSolve:
    """Maximize t over (Q, sigma, Gram freedom) with Q <= I, every sigma >= 0, every Gram >= t I."""
    A, B, C, n = data.A, data.B, data.C, data.n
    k = float(k_h[0])
    om_hat = [float(np.asarray(w, float)[0]) / data.w0 for w in omegas]
    nmI, sig_l, zeros = _layout(n, len(om_hat))
    bQ = sym_basis(nmI)
    n_sig = sum(sym_basis(size).shape[0] for *_x, size in sig_l)
    n_lam = sum(Z.shape[0] for Z in zeros)
    nv = bQ.shape[0] + n_sig + n_lam

    n_lin = bQ.shape[0] + n_sig  # (Q, sigma): the forms are linear in them
    dys = [dynamics(A, B, C, k, om) for om in om_hat]
    lin = [blk for dy in dys for blk in _per_variable(dy, bQ, sig_l)]  # per block: (n_lin, size, size)
    blocks = []
    start = n_lin
    for q, Z in enumerate(zeros):
        F = np.zeros((nv,) + Z.shape[1:])
        F[:n_lin] = lin[q]
        F[start:start + Z.shape[0]] = Z
        start += Z.shape[0]
        blocks.append(LMIBlock(np.zeros(Z.shape[1:]), F))
    pos = bQ.shape[0]
    for _name, _i, size in sig_l:  # sigma >= 0
        b = sym_basis(size)
        F = np.zeros((nv, size, size))
        F[pos:pos + b.shape[0]] = b
        pos += b.shape[0]
        blocks.append(LMIBlock(np.zeros((size, size)), F, with_t=False))
    F = np.zeros((nv, nmI, nmI))
    F[:bQ.shape[0]] = -bQ
    blocks.append(LMIBlock(np.eye(nmI), F, with_t=False))  # Q <= I (the scale of V)
    sol = maximize_margin(blocks, np.full(nv, -np.inf), np.full(nv, np.inf), t_max=1.0)
    Q, sig, lam = _unpack(sol.v, n, len(om_hat))
    fs = [f for dy in dys for f in forms(dy, Q, sig)]
    grams = [f + np.einsum("k,kij->ij", l, Z) for f, l, Z in zip(fs, lam, zeros)]
    grams = [[0.5 * (g + g.T) for g in grams[4 * i:4 * i + 4]] for i in range(len(om_hat))]
    return QuarticSolve(0.5 * (Q + Q.T), sig, grams, float(sol.t), str(sol.status))


def _psd_strict(S: np.ndarray) -> np.ndarray:
    """S itself when its eigenvalues clear 1e-10 of its largest, else with the small ones raised to that
    (solver round-off can leave -1e-12; a larger floor would move the decrease forms by more than their margin)."""
    S = 0.5 * (S + S.T)
    w, U = np.linalg.eigh(S)
    floor = 1e-10 * max(float(np.max(np.abs(w))), 1e-300)
    if w[0] >= floor:
        return S
    return (U * np.maximum(w, floor)) @ U.T


def _project(G, target):
    """G changed, entry by entry within each monomial's Gram entries, so that m' G m = m' target m exactly."""
    nv = int(round((np.sqrt(8 * G.shape[0] + 1) - 1) / 2))
    G = G.copy()
    want, have = coefficients(target), coefficients(G)
    for grp, w, h in zip(_groups(nv), want, have):
        r = (w - h) / sum(1 if i == j else 2 for i, j in grp)  # spread equally over the group's entries
        for i, j in grp:
            G[i, j] += r
            if i != j:
                G[j, i] += r
    return G


@dataclass(frozen=True)
class QuarticV:
    """The published quartic V in the plant's coordinates and real time."""

    Q: np.ndarray  # Gram of V_I in m(x, u)
    sigma_J: np.ndarray  # V_G = V_I(x, k C x) - F(x) x' sigma_J x


def plant_check(data: LoopData, k_h: np.ndarray, omegas: list[np.ndarray], qs: QuarticSolve):
    """(QuarticV, recheck.PlantCheck): every form rebuilt from the plant file's A, B, C in 50 digits.

    xi_hat = S xi, S = diag(Tinv, 1), so m(xi_hat) = T_S m(xi), Q = T_S' Q_hat T_S and each sigma = S' sigma_hat S
    times the time scaling (decrease forms in tau = w0 t are w0 times smaller; F_hat = F / w0). The solver's
    Gram matrices are moved the same way and projected onto the rebuilt forms' coefficients; the check is
    the smallest eigenvalue of each (diagonally scaled), and of each sigma: all must be > 0."""
    import mpmath as mp

    from higs_cli.loop import recheck

    n, w0 = data.n, data.w0
    S = np.eye(n + 1)
    S[:n, :n] = data.Tinv
    Sx = data.Tinv
    TS, TSx = substitution(S), substitution(Sx)
    Q = TS.T @ qs.Q @ TS
    Q = 0.5 * (Q + Q.T)
    sig = {"dI": [w0 * (S.T @ _psd_strict(s) @ S) for s in qs.sig["dI"]],
           "pI": [S.T @ _psd_strict(s) @ S for s in qs.sig["pI"]],
           "J": Sx.T @ _psd_strict(qs.sig["J"]) @ Sx / w0, "dG": Sx.T @ _psd_strict(qs.sig["dG"]) @ Sx,
           "pG": Sx.T @ _psd_strict(qs.sig["pG"]) @ Sx / w0}
    sig = {key: ([0.5 * (s + s.T) for s in val] if isinstance(val, list) else 0.5 * (val + val.T))
           for key, val in sig.items()}
    scale = [w0, 1.0, w0, 1.0]
    moves = [TS, TS, TSx, TSx]
    dmax, pmin, vmin, prec = -np.inf, np.inf, np.inf, "float64 after 50-digit assembly"
    with mp.workdps(recheck.DPS):
        A, B, C = recheck._mp(data.ss.A), recheck._mp(data.ss.B), recheck._mp(data.ss.C)
        Qm = recheck._mp(Q)
        sm = {key: ([recheck._mp(s) for s in val] if isinstance(val, list) else recheck._mp(val))
              for key, val in sig.items()}
        for S_ in [s for s in sm["dI"] + sm["pI"]] + [sm["J"], sm["dG"], sm["pG"]]:
            v, f64 = recheck._extreme(S_, False)
            pmin = min(pmin, v)
            prec = prec if f64 else "50 digits"
        for om, grams in zip(omegas, qs.grams):
            dy = dynamics(A, B, C, recheck._mp(k_h)[0], recheck._mp(np.asarray(om, float))[0])
            targets = forms(dy, Qm, sm)
            for q, (tgt, G_hat) in enumerate(zip(targets, grams)):
                Tm = recheck._mp(moves[q])
                G = _project(scale[q] * (Tm.T @ recheck._mp(G_hat) @ Tm), tgt)
                v, f64 = recheck._extreme(0.5 * (G + G.T), False)
                prec = prec if f64 else "50 digits"
                if q in (0, 2):
                    dmax = max(dmax, -v)
                else:
                    vmin = min(vmin, v)
    # P_min_eig: the positivity Gram matrices' (V > 0); positivity_min_eig also covers every sigma
    return QuarticV(Q, sig["J"]), recheck.PlantCheck(dmax, min(pmin, vmin), vmin, prec)


def solve_and_check(data: LoopData, k_h: np.ndarray, omegas: list[np.ndarray]):
    """(QuarticSolve, QuarticV or None, PlantCheck or None) for one gain; one channel and at most
    MAX_STATES plant states only (else None, None, None)."""
    if data.m != 1 or data.n > MAX_STATES:
        return None, None, None
    qs = solve(data, k_h, omegas)
    if not qs.t > 0:
        return qs, None, None
    V, pc = plant_check(data, k_h, omegas, qs)
    return qs, V, pc


def lyapunov_value(A, B, C, k, omega, V: QuarticV, x, u, gain) -> np.ndarray:
    """The quartic V at samples (plant coordinates): V_I(x, u) while integrating, V_G(x) in gain mode."""
    x, u, gain = np.atleast_2d(x), np.atleast_2d(u), np.atleast_2d(gain).astype(bool)
    out = np.empty(x.shape[0])
    mons = monomials(x.shape[1] + 1)
    for q in range(x.shape[0]):
        xi = np.concatenate([x[q], [k * float((C @ x[q])[0]) if gain[q, 0] else u[q, 0]]])
        mv = np.array([xi[a] * xi[b] for a, b in mons])
        out[q] = mv @ V.Q @ mv
        if gain[q, 0]:
            e = float((C @ x[q])[0])
            ed = float((C @ (A @ x[q] + B[:, 0] * k * e))[0])
            out[q] -= (omega * e ** 2 - k * e * ed) * (x[q] @ V.sigma_J @ x[q])
    return out
