"""Plant builders, realization transforms and independent oracles for the issue-9 acceptance tests.

Nothing here calls :mod:`higs_cli.ni`: the truth of every plant comes from its construction (modal
sums, residues and Jordan structure chosen by hand), closed forms, and 50-digit mpmath evaluation
of lambda_min(j(G(jw) - G(jw)^*)) from the stored floats.
"""

from __future__ import annotations

from dataclasses import replace

import mpmath as mp
import numpy as np

from higs_cli.plant import Plant, Precision, StateSpace

NI_OK = ("strictly_ni", "ni")


def SS(A, B, C, D=None) -> StateSpace:
    A, B, C = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C))
    D = np.zeros((C.shape[0], B.shape[1])) if D is None else np.atleast_2d(np.asarray(D, float))
    return StateSpace(A, B, C, D)


def P(ss: StateSpace, name: str = "p9", precision: Precision | None = None) -> Plant:
    return Plant(name=name, ss=ss, precision=precision, source_file=f"{name}.yaml")


def check_named(result, prefix: str):
    """The first check whose name starts with ``prefix`` (names may gain detail), or None."""
    for c in result.checks:
        if c.name == prefix or c.name.startswith(prefix):
            return c
    return None


# ------------------------------------------------------------------ realization transforms
def similarity(ss: StateSpace, cond: float, rng: np.random.Generator) -> StateSpace:
    """A' = T^-1 A T, B' = T^-1 B, C' = C T with T = U diag(sigma) V^T, cond(T) = ``cond``.

    Full-precision floats; T^-1 = V diag(1/sigma) U^T is formed from the factors (no inversion).
    """
    n = ss.n_states
    U, _ = np.linalg.qr(rng.normal(size=(n, n)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    sig = np.logspace(0, np.log10(cond), n) if n > 1 else np.ones(1)
    T = U @ np.diag(sig) @ V.T
    Ti = V @ np.diag(1.0 / sig) @ U.T
    return StateSpace(Ti @ ss.A @ T, Ti @ ss.B, ss.C @ T, ss.D.copy())


def rotate(ss: StateSpace, rng: np.random.Generator) -> StateSpace:
    """An orthogonal change of coordinates (cond 1)."""
    Q, _ = np.linalg.qr(rng.normal(size=(ss.n_states, ss.n_states)))
    return StateSpace(Q.T @ ss.A @ Q, Q.T @ ss.B, ss.C @ Q, ss.D.copy())


# outputs x 1e-6, inputs x 1e3, time in ms: y' = OUT y, u' = INP u, t' = t / TIME (t' in ms)
OUT, INP, TIME = 1e-6, 1e3, 1e-3


def units_change(ss: StateSpace) -> StateSpace:
    """The same plant in new units: G'(s') = OUT G(s' / TIME) / INP, so every frequency scales by TIME.

    dx/dt' = TIME (A x + B u), u = u' / INP, y' = OUT (C x + D u).
    """
    return StateSpace(ss.A * TIME, ss.B * (TIME / INP), ss.C * OUT, ss.D * (OUT / INP))


def units_precision(pr: Precision | None) -> Precision | None:
    """The precision box of :func:`units_change` (each entry's uncertainty scales like the entry)."""
    if pr is None:
        return None
    return Precision(pr.dA * TIME, pr.dB * (TIME / INP), pr.dC * OUT, pr.dD * (OUT / INP), pr.mode)


def permute(ss: StateSpace, perm) -> StateSpace:
    """The same channel permutation on inputs and outputs: G' = Pi G Pi^T (collocation kept)."""
    perm = np.asarray(perm)
    return StateSpace(ss.A.copy(), ss.B[:, perm], ss.C[perm, :], ss.D[np.ix_(perm, perm)])


def transformed_plant(plant: Plant, ss: StateSpace, tag: str, precision="drop") -> Plant:
    pr = None if precision == "drop" else precision
    return replace(plant, ss=ss, precision=pr, frd=None, name=f"{plant.name}_{tag}", expect={})


# ------------------------------------------------------------------ oracles
def G_mp(ss: StateSpace, w: float, dps: int = 50):
    """G(jw) from the stored floats, exactly converted, in ``dps``-digit arithmetic (mpmath matrix)."""
    with mp.workdps(dps):
        n = ss.n_states
        M = mp.mpc(0, w) * mp.eye(n) - mp.matrix(ss.A.tolist())
        X = mp.matrix(n, ss.n_inputs)
        for j in range(ss.n_inputs):  # lu_solve takes one right-hand side at a time
            x = mp.lu_solve(M, mp.matrix(ss.B[:, j].tolist()))
            for i in range(n):
                X[i, j] = x[i]
        return mp.matrix(ss.C.tolist()) * X + mp.matrix(ss.D.tolist())


def lam_min_mp(ss: StateSpace, w: float, dps: int = 50) -> float:
    """lambda_min(j(G(jw) - G(jw)^*)) at ``dps`` digits (eigenvalues of the Hermitian matrix in mpmath)."""
    with mp.workdps(dps):
        G = G_mp(ss, w, dps) if ss.n_states else mp.matrix(ss.D.tolist())
        H = mp.mpc(0, 1) * (G - G.transpose_conj())
        H = (H + H.transpose_conj()) / 2
        ev = mp.eighe(H, eigvals_only=True)
        return float(min(mp.re(e) for e in ev))


def roundoff_bound(ss: StateSpace, w: float) -> float:
    """First-order bound on how far |delta(j(G(jw) - G(jw)^*))| can move when every entry of A, B, C, D
    moves by eps of its own magnitude: 2 eps || |C R| |A| |R B| + |C| |R B| + |C R| |B| + |D| ||_2,
    R = (jw I - A)^-1 (componentwise perturbation theory of C R B + D)."""
    n = ss.n_states
    R = np.linalg.inv(1j * w * np.eye(n) - ss.A)
    CR, RB = np.abs(ss.C @ R), np.abs(R @ ss.B)
    E = CR @ np.abs(ss.A) @ RB + np.abs(ss.C) @ RB + CR @ np.abs(ss.B) + np.abs(ss.D)
    return 2 * np.finfo(float).eps * float(np.linalg.norm(E, 2))


def real_violation(ss: StateSpace, margin: float = 16.0, grid=None):
    """A frequency where lambda_min (50 digits) < -margin * roundoff_bound, i.e. a violation no
    round-off-level change of the entries can remove; None when there is none on the grid."""
    grid = np.logspace(-3, 7, 101) if grid is None else grid
    ratio = []
    for w in grid:
        R = np.linalg.solve(1j * w * np.eye(ss.n_states) - ss.A, ss.B)
        ratio.append(lam_min_closed(ss.C @ R + ss.D) / roundoff_bound(ss, w))
    w = float(grid[int(np.argmin(ratio))])
    return w if lam_min_mp(ss, w) < -margin * roundoff_bound(ss, w) else None


def bisect_sign_change(f, lo: float, hi: float, rtol: float = 1e-12) -> float:
    """The sign change of f in [lo, hi] by geometric bisection (f(lo) and f(hi) of opposite signs)."""
    flo = f(lo)
    assert flo * f(hi) < 0
    while hi / lo - 1 > rtol:
        mid = np.sqrt(lo * hi)
        fm = f(mid)
        if fm * flo > 0:
            lo, flo = mid, fm
        else:
            hi = mid
    return float(np.sqrt(lo * hi))


def edge_uncertainty(ss, w_edge: float, units: float = 10.0) -> float:
    """Relative uncertainty of a sign change of lambda_min when every entry is known to ``units`` eps
    of its magnitude: units * roundoff_bound / |w d lambda / dw| (50-digit central difference)."""
    h = 1e-4
    slope = (lam_min_mp(ss, w_edge * (1 + h)) - lam_min_mp(ss, w_edge * (1 - h))) / (2 * h)
    return units * roundoff_bound(ss, w_edge) / abs(slope)


def assert_edge(band, which: str, oracle: float, unc: float) -> None:
    """A band edge at ``oracle`` (rad/s): a number within max(1e-6, unc) relative; or, when the data
    cannot give 6 digits (unc > 1e-8), null with edge_limited_by_roundoff and outer bounds that still
    contain the true edge (lo_bound <= edge, hi_bound >= edge)."""
    val = getattr(band, f"{which}_rad_s")
    if val is not None:
        assert abs(val / oracle - 1) <= max(1e-6, unc), (band, oracle, unc)
        return
    assert unc > 1e-8 and getattr(band, "edge_limited_by_roundoff", False), (band, oracle, unc)
    bound = getattr(band, f"{which}_bound_rad_s", None)
    if bound is not None:
        assert (bound <= oracle) if which == "lo" else (bound >= oracle), (band, oracle)


def lam_min_closed(G: np.ndarray) -> float:
    """lambda_min(j(G - G^*)) of one complex matrix (numpy, for closed-form G)."""
    H = 1j * (G - G.conj().T)
    return float(np.linalg.eigvalsh(0.5 * (H + H.conj().T))[0])


def hermitian_eigs_mp(M: np.ndarray, dps: int = 50) -> list[float]:
    """Eigenvalues of the Hermitian part of a float matrix, in mpmath (exact conversion of the floats)."""
    with mp.workdps(dps):
        X = mp.matrix(M.tolist())
        H = (X + X.transpose_conj()) / 2
        return sorted(float(mp.re(e)) for e in mp.eighe(H, eigvals_only=True))


# ------------------------------------------------------------------ physical plants
def rigid_flexible(m_free: float, m2: float, k: float, c: float) -> StateSpace:
    """A free mass m_free with m2 on a spring k / damper c, force and position of the free mass.

    G(s) = (m2 s^2 + c s + k) / (s^2 (m_free m2 s^2 + (m_free + m2)(c s + k))): a double pole at the
    origin with lim s^2 G = 1 / (m_free + m2) > 0 and a damped (c > 0) or lossless (c = 0) mode: NI.
    """
    from higs_cli.lti.models import mass_spring_chain

    return mass_spring_chain([m_free, m2], [0.0, k], [0.0, c], [0], grounded=False)


def rigid_modal(r0: np.ndarray, omega, zeta, phi: np.ndarray) -> StateSpace:
    """R0 / s^2 (R0 = F F^T given by factors in ``r0``: columns are rigid-body shape vectors,
    or explicit (phi_in, phi_out) pairs) + a collocated modal part. State per mode (q, dq)."""
    from higs_cli.lti.models import modal_plant

    fin, fout = r0 if isinstance(r0, tuple) else (r0, r0)
    k = fin.shape[1]
    A0 = np.zeros((2 * k, 2 * k))
    B0 = np.zeros((2 * k, fin.shape[0]))
    C0 = np.zeros((fout.shape[0], 2 * k))
    for i in range(k):
        A0[2 * i, 2 * i + 1] = 1.0
        B0[2 * i + 1] = fin[:, i]
        C0[:, 2 * i] = fout[:, i]
    fl = modal_plant(omega, zeta, phi)
    n0, n1 = 2 * k, fl.n_states
    A = np.block([[A0, np.zeros((n0, n1))], [np.zeros((n1, n0)), fl.A]])
    return SS(A, np.vstack([B0, fl.B]), np.hstack([C0, fl.C]))


def append_hidden_mode(ss: StateSpace, omega: float, zeta: float, kind: str) -> StateSpace:
    """Append a mode (q, dq) that the input cannot reach (``kind="uncontrollable"``: B rows zero,
    C sees it) or the output cannot see (``"unobservable"``); zeta < 0 makes it unstable.
    G(s) is unchanged by construction."""
    n, m, p = ss.n_states, ss.n_inputs, ss.n_outputs
    Ah = np.array([[0.0, 1.0], [-omega ** 2, -2 * zeta * omega]])
    A = np.block([[ss.A, np.zeros((n, 2))], [np.zeros((2, n)), Ah]])
    Bh = np.zeros((2, m)) if kind == "uncontrollable" else np.vstack([np.zeros(m), np.ones(m)])
    Ch = np.zeros((p, 2)) if kind == "unobservable" else np.hstack([np.ones((p, 1)), np.zeros((p, 1))])
    return StateSpace(A, np.vstack([ss.B, Bh]), np.hstack([ss.C, Ch]), ss.D.copy())
