"""Structural NI checks that need no solver: each gives an exact failure reason.

Tolerances are round-off only: the evaluation's own error (``kappa * eps * norms``, kappa = 100 n,
plus the disagreement of two computations in different coordinates) and the data's round-off
(every entry known to eps of its own magnitude, propagated componentwise to first order), so they
scale with the data they judge (docs/ni_certification.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from higs_cli.ni.result import Check
from higs_cli.ni.stability import EIG_BACKWARD, HIDDEN_FACTOR, axis_checks, hidden_modes
from higs_cli.plant import StateSpace

_EPS = np.finfo(float).eps


@dataclass(frozen=True)
class Structure:
    """Numbers found by :func:`structural_checks`, used for verdicts and band causes."""

    checks: tuple[Check, ...]
    poles: np.ndarray
    stable: bool
    hurwitz: bool
    origin_poles: int
    imag_axis_poles: tuple[complex, ...]
    minimal: bool
    det_ok: bool
    G0: np.ndarray | None
    skew_G0: float  # ||G0 - G0^T||_2 / 2 (0 when G0 does not exist)
    Q_eig: np.ndarray  # eigenvalues of CB + B^T C^T
    D_skew: float
    failed_causes: tuple[str, ...]
    undecided: tuple[str, ...] = ()  # what the data cannot decide at their own round-off level
    pole_clusters: tuple = ()  # higs_cli.ni.poles.PoleCluster, one per cluster
    hidden_note: str = ""  # non-minimal realization: which mode is hidden
    # radii of the Markov terms CB + B^T C^T, CAB - (CAB)^T, CA^2B + (CA^2B)^T (what the data's round-off
    # and the products' own error can move them): above the poles they bound H(w)'s error as r_k / w^(k+1)
    markov_radii: tuple[float, float, float] = (0.0, 0.0, 0.0)


def markov_radii(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[float, float, float]:
    """Radii of H_k = CB + B^T C^T, CAB - (CAB)^T, CA^2B + (CA^2B)^T, the Markov terms of j(G - G*).

    Componentwise, with the checks' safety factor kappa = 100 n: entries known to eps of their
    magnitude move C A^k B by (k + 2) eps |C| |A|^k |B|, and forming the product in floating point
    adds at most (k + 1) n eps |C| |A|^k |B| (the standard bound for a product of k + 2 matrices);
    kappa eps |C| |A|^k |B| covers both for k <= 2, and the symmetric or skew sum doubles it. An
    exactly zero product of exactly placed entries (position outputs, force inputs: |C||B| = 0)
    has radius 0: the data decide it, and a 1/w^2 term next to it is seen."""
    n = A.shape[0]
    if n == 0:
        return (0.0, 0.0, 0.0)
    kappa = 100.0 * n
    aA, M = np.abs(A), np.abs(B)
    out = []
    for _ in range(3):
        out.append(float(2.0 * kappa * _EPS * np.linalg.norm(np.abs(C) @ M, 2)))
        M = aA @ M
    return (out[0], out[1], out[2])


def structural_checks(ss: StateSpace, T: np.ndarray, Tinv: np.ndarray, blocks=()) -> Structure:
    """Square is checked by the caller. ``T`` are the well-conditioned coordinates (x = T z)."""
    A, B, C, D = ss.A, ss.B, ss.C, ss.D
    n = ss.n_states
    kappa = 100.0 * max(n, 1)
    from higs_cli.lti.structure import cond2, norm2, solve

    # spectral norms and cond(A) block by block when A is block diagonal (the same numbers, no n^3 SVD)
    nA, nB, nC, nD = (max(norm2(M), 1e-300) if M.size else 1e-300 for M in (A, B, C, D))
    checks: list[Check] = []
    causes: list[str] = []

    # --- stability, lossless modes, origin poles: decided per pole cluster with round-off radii
    # (:mod:`higs_cli.ni.stability`); Am = T^-1 A T are the well-conditioned coordinates
    ax = axis_checks(A, B, C) if n else None
    poles = ax.poles.poles if ax is not None else np.empty(0, complex)
    Am, Bm, Cm = Tinv @ A @ T, Tinv @ B, C @ T
    nAm = max(norm2(Am), 1e-300) if n else 1e-300
    is_origin = ax.is_origin if ax is not None else np.zeros(0, bool)
    stable = ax.stable if ax is not None else True
    hurwitz = ax.hurwitz if ax is not None else True
    origin = int(np.sum(is_origin))
    axis_list = [complex(0.0, w) for w in ax.axis_freqs] if ax is not None else []
    undecided: list[str] = list(ax.undecided) if ax is not None else []
    if ax is not None:
        checks.extend(ax.checks)
        causes.extend(ax.causes)

    # --- minimality: PBH rank test per pole cluster on its invariant subspace (left factor L B and
    # C Z1 of the spectral projector), relative to how far round-off in A moves that subspace
    hm = hidden_modes(ax.poles, B, C) if ax is not None else []
    worst_c = min((h[1] / h[3] for h in hm), default=np.inf)
    worst_o = min((h[2] / h[3] for h in hm), default=np.inf)
    hidden = [h for h in hm if min(h[1], h[2]) <= HIDDEN_FACTOR * h[3]]
    minimal = not hidden
    pbh = float(min(worst_c, worst_o)) if hm else 1.0
    desc = "; ".join(f"{'uncontrollable' if h[1] <= HIDDEN_FACTOR * h[3] else 'unobservable'} (at the data's precision) mode at {h[0]:.6g} "
                     f"(controllability {h[1]:.3g}, observability {h[2]:.3g}, round-off level {h[3]:.2g})"
                     for h in hidden)
    checks.append(Check("minimal", minimal, pbh,
                        "PBH rank test on each pole cluster's invariant subspace (sigma_k(L B), sigma_k(C Z1), "
                        f"relative, divided by the round-off level): min {worst_c:.3g} (B), {worst_o:.3g} (C); "
                        f"hidden below {HIDDEN_FACTOR:g}" + (f"; {desc}" if desc else "")))
    hidden_note = (f"non-minimal realization: {desc}. G(s) does not see this mode; the verdict is for G(s) "
                   "together with internal stability of the given realization (an unstable hidden mode is not NI), "
                   "and the NI-lemma certificate (it needs a minimal realization) is not attempted") if hidden else ""

    # --- det A != 0
    amin = float(np.min(np.abs(poles))) if n else 0.0
    amax = float(np.max(np.abs(poles))) if n else 1.0
    # consistent with the origin poles found above (a Jordan block there splits to +-sqrt(eps))
    det_ok = bool(n == 0 or (amin > kappa * _EPS * amax and not np.any(is_origin)))
    checks.append(Check("det A != 0", det_ok, amin / amax if amax > 0 else 0.0,
                        "min|lambda| / max|lambda|" + ("" if det_ok else
                        "; poles at the origin: generalized NI test used; the HIGS stability theorem needs det A != 0")))

    # --- D = D^T
    d_skew = float(np.linalg.norm(D - D.T, 2) / 2) if D.size else 0.0
    d_ok = d_skew <= 4 * _EPS * nD
    checks.append(Check("D = D^T", d_ok, d_skew, "||D - D^T|| / 2"))
    if not d_ok:
        causes.append(f"skew D (||D - D^T||/2 = {d_skew:.3g})")

    # --- G(0): symmetric and G(0) - D >= 0
    G0 = None
    skew_g0 = 0.0
    X = None
    if det_ok and n:
        try:  # eig may see no zero pole while LU still finds an exactly singular A (round-off)
            X = solve(A, B)
        except np.linalg.LinAlgError:
            X = None
    if X is not None:
        G0 = D - C @ X
        # round-off level of G(0) from the data, not from cond(A): the componentwise first-order
        # effect of eps-perturbed entries, plus 8x the disagreement with G(0) computed in the
        # well-conditioned coordinates (the solve's own error)
        from higs_cli.ni.bands import Evaluator

        try:
            G0m = D - Cm @ np.linalg.solve(Am, Bm)
            disc0 = float(np.linalg.norm(G0m - (D - C @ X), 2))
        except np.linalg.LinAlgError:
            disc0 = np.inf
        rd0 = float(Evaluator(ss, poles).data_radius(np.zeros(1))[0])
        # the solve's own error: LU with partial pivoting is backward stable, (A + dA) X = B with
        # |dA| <= p(n) eps |L||U|, p(n) taken as 10 n (as the eigensolver's, stability.EIG_BACKWARD), and
        # C X adds n eps |C||X|: the data radius's first-order expression with eps scaled by 1 + 10 n
        # (a plant rebuilt as B = -A Y C^T has G(0) = C Y C^T exactly; computed, its skew part reached
        # 4.4x the data radius)
        tol_g0 = (1.0 + EIG_BACKWARD * n) * rd0 + 8.0 * disc0 + 4 * _EPS * nD
        skew_g0 = float(np.linalg.norm(G0 - G0.T, 2) / 2)
        ok = skew_g0 <= tol_g0
        checks.append(Check("G(0) = G(0)^T", ok, skew_g0, f"||G0 - G0^T|| / 2 (round-off level {tol_g0:.2g})"))
        if not ok:
            causes.append(f"skew G(0) (||G0 - G0^T||/2 = {skew_g0:.3g})")
        e = np.linalg.eigvalsh(0.5 * (G0 + G0.T) - 0.5 * (D + D.T))
        ok = e[0] >= -tol_g0
        checks.append(Check("G(0) - D >= 0", bool(ok), float(e[0]), "eig(sym(G0) - D) = [" + ", ".join(f"{v:.6g}" for v in e) + "]"))
        if not ok:
            causes.append("G(0) - D not positive semidefinite")
        Y2 = solve(A, X)
        M1 = C @ Y2
        M1 = M1 + M1.T
        e1 = np.linalg.eigvalsh(M1) if skew_g0 <= tol_g0 else None
        tol1 = kappa * _EPS * cond2(A) ** 2 * nC * max(np.linalg.norm(Y2, 2), 1e-300)
        if e1 is not None:
            checks.append(Check("w -> 0: CA^-2B + (CA^-2B)^T >= 0", bool(e1[0] >= -tol1), float(e1[0]),
                                "first-order term of j(G - G*) at low frequency (necessary)"))
    elif n == 0:  # a static gain: G(s) = D for all s
        G0 = D.astype(float).copy()
        checks.append(Check("G(0) = G(0)^T", d_ok, d_skew, "no states: G(s) = D, checked by D = D^T"))
    elif det_ok and n:
        # eig sees no pole at 0 but LU finds A exactly singular: round-off decides, not the data
        checks.append(Check("G(0) = G(0)^T", True, None, "A is numerically singular (LU) although no pole is at the "
                            "origin: G(0) cannot be computed; not decided"))
        undecided.append("A is singular to working precision (LU) although no pole cluster is at the origin: "
                         "G(0) and the low-frequency terms are not decided by the data")
    else:
        checks.append(Check("G(0) = G(0)^T", True, None, "G(0) does not exist (poles at the origin); see the frequency test"))

    # --- CB + B^T C^T >= 0 and the next Markov terms on its null space
    CB = C @ B
    Q = CB + CB.T
    qe, qv = np.linalg.eigh(Q)
    aA, aB, aC = np.abs(A), np.abs(B), np.abs(C)
    # Markov terms are judged against the data's round-off: entries known to eps of their magnitude
    # move C A^k B by up to (k + 2) eps |C| |A|^k |B| (large where the given matrices cancel)
    tol_q = kappa * _EPS * nC * nB + 4.0 * _EPS * float(np.linalg.norm(aC @ aB, 2))
    q_ok = qe[0] >= -tol_q
    checks.append(Check("CB + B^T C^T >= 0", bool(q_ok), float(qe[0]),
                        "eig = [" + ", ".join(f"{v:.6g}" for v in qe) + f"] (round-off level {tol_q:.2g})"))
    if not q_ok:
        causes.append(f"indefinite CB + B^T C^T (eigenvalue {qe[0]:.4g})")
    # the next Markov terms and their radii: the data's round-off and the products' own error, computed
    # in both coordinates (Markov parameters are similarity invariant; eps ||A||^2 in (q, dq/dt)
    # coordinates hides a 1/w^3 sign), the smaller one's floor plus their disagreement
    nBm, nCm = (max(np.linalg.norm(M, 2), 1e-300) if M.size else 1e-300 for M in (Bm, Cm))
    CAB, CABm = (C @ A @ B, Cm @ Am @ Bm) if n else (np.zeros_like(Q), np.zeros_like(Q))
    CA2B, CA2Bm = (C @ A @ A @ B, Cm @ Am @ Am @ Bm) if n else (np.zeros_like(Q), np.zeros_like(Q))
    tol2 = (kappa * _EPS * min(nC * nA * nB, nCm * nAm * nBm) + 2 * float(np.linalg.norm(CAB - CABm, 2))
            + 6.0 * _EPS * float(np.linalg.norm(aC @ aA @ aB, 2))) if n else 0.0
    tol3 = (kappa * _EPS * min(nC * nA ** 2 * nB, nCm * nAm ** 2 * nBm) + 2 * float(np.linalg.norm(CA2B - CA2Bm, 2))
            + 8.0 * _EPS * float(np.linalg.norm(aC @ aA @ aA @ aB, 2))) if n else 0.0
    null = np.abs(qe) <= tol_q
    if q_ok and np.any(null):
        Nn, R = qv[:, null], qv[:, ~null]
        K = CAB - CAB.T
        k_n = float(np.linalg.norm(Nn.T @ K @ Nn, 2))
        ok2 = k_n <= tol2
        checks.append(Check("w -> inf: CAB symmetric on null(CB + B^T C^T)", bool(ok2), k_n,
                            "||N^T (CAB - (CAB)^T) N|| (the 1/w^2 term, must vanish)"))
        if not ok2:
            causes.append("skew CAB on the null space of CB + B^T C^T (1/w^2 term at high frequency)")
        else:
            H3 = -(CA2B + CA2B.T)
            M3 = Nn.T @ H3 @ Nn
            if R.shape[1]:
                L = R.T @ K @ Nn
                M3 = M3 - L.T @ np.linalg.solve(R.T @ Q @ R, L)
            e3 = np.linalg.eigvalsh(0.5 * (M3 + M3.T))
            ok3 = e3[0] >= -tol3
            # a term that is zero within its radius decides nothing about the sign at infinity: the
            # frequency test (which samples far above the poles) is left to decide it
            zero3 = bool(np.all(np.abs(e3) <= tol3))
            checks.append(Check("w -> inf: -(CA^2B + (CA^2B)^T) >= 0 on null(CB + B^T C^T)", bool(ok3), float(e3[0]),
                                "the 1/w^3 term on the null space (with the Schur correction of the 1/w^2 term)"
                                + (f"; zero within its radius {tol3:.2g}: not decided here, the frequency test "
                                   "decides the sign at high frequency" if zero3 else "")))
            if not ok3:
                causes.append("1/w^3 Markov term negative on the null space of CB + B^T C^T")
    return Structure(tuple(checks), poles, stable, hurwitz, origin, tuple(axis_list), minimal, det_ok, G0,
                     skew_g0, qe, d_skew, tuple(causes), tuple(undecided),
                     ax.poles.clusters if ax is not None else (), hidden_note, markov_radii(A, B, C))
