"""Structural NI checks that need no solver: each gives an exact failure reason.

Tolerances are floating-point round-off only, scaled with the data norms
(``kappa * eps * norms``, kappa = 100 n); exact data get nothing more.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..plant import StateSpace
from .result import Check

_EPS = np.finfo(float).eps


def _nullity(M: np.ndarray, tol: float) -> int:
    s = np.linalg.svd(M, compute_uv=False)
    return int(np.sum(s <= tol))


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


def structural_checks(ss: StateSpace, T: np.ndarray, Tinv: np.ndarray, blocks=()) -> Structure:
    """Square is checked by the caller. ``T`` are the well-conditioned coordinates (x = T z)."""
    A, B, C, D = ss.A, ss.B, ss.C, ss.D
    n = ss.n_states
    kappa = 100.0 * max(n, 1)
    nA, nB, nC, nD = (max(np.linalg.norm(M, 2), 1e-300) if M.size else 1e-300 for M in (A, B, C, D))
    checks: list[Check] = []
    causes: list[str] = []

    # --- stability: Re(lambda) <= 0, imaginary-axis poles semisimple (origin: Jordan blocks <= 2)
    poles = np.linalg.eigvals(A) if n else np.empty(0, complex)
    tol_re = kappa * _EPS * nA
    max_re = float(np.max(poles.real)) if n else -np.inf
    on_axis = poles[np.abs(poles.real) <= tol_re] if n else poles
    stable = bool(max_re <= tol_re)
    hurwitz = bool(max_re < -tol_re)
    detail = f"max Re(lambda) = {max_re:.6g} (round-off level {tol_re:.2g})"
    origin = int(np.sum(np.abs(on_axis) <= tol_re))
    axis_list: list[complex] = []
    Am, Bm, Cm = Tinv @ A @ T, Tinv @ B, C @ T
    nAm = max(np.linalg.norm(Am, 2), 1e-300)
    if stable and on_axis.size:
        # poles closer than this are treated as one repeated pole (distinct modes 0.5% apart are not)
        rtol = 1e-7 * max(np.max(np.abs(poles)), 1e-300)
        seen: list[complex] = []
        for lam in on_axis:
            if any(abs(lam - s) <= rtol for s in seen):
                continue
            seen.append(lam)
            k = int(np.sum(np.abs(poles - lam) <= rtol))
            if abs(lam) <= tol_re:
                k2 = _nullity(A @ A, kappa * _EPS * nA ** 2)
                k3 = _nullity(A @ A @ A, kappa * _EPS * nA ** 3)
                if k3 > k2:
                    stable = False
                    detail += "; a pole at the origin of multiplicity > 2 (Jordan block > 2)"
            else:
                w = abs(lam.imag)
                g = _nullity(Am - 1j * w * np.eye(n), 1e3 * kappa * _EPS * nAm)
                if g < k:
                    stable = False
                    detail += f"; repeated pole at +-{w:.6g}j is not semisimple"
            axis_list.append(complex(0.0, abs(lam.imag)))
        detail += f"; {on_axis.size} pole(s) on the imaginary axis ({origin} at the origin)"
    checks.append(Check("stable", stable, max_re, detail))
    # lossless modes: H(w) = 0 between imaginary-axis poles, so the frequency test cannot see their
    # sign; NI needs the residue K = lim (s - jw0) j G(s) to be Hermitian PSD at every such pole
    axis_nz = [p for p in axis_list if abs(p.imag) > 0]
    if stable and axis_nz:
        lam_m, V = np.linalg.eig(Am)
        try:
            W = np.linalg.inv(V)
        except np.linalg.LinAlgError:
            W = None
        worst_r, where = np.inf, None
        if W is not None:
            for p in axis_nz:
                idx = np.abs(lam_m - p) <= 1e-7 * max(np.max(np.abs(lam_m)), 1e-300)
                if not np.any(idx):
                    continue
                R = Cm @ V[:, idx] @ W[idx] @ Bm
                K = 1j * R
                nr = max(np.linalg.norm(R, 2), 1e-300)
                herm_err = np.linalg.norm(K - K.conj().T, 2) / nr
                kmin = np.linalg.eigvalsh(0.5 * (K + K.conj().T))[0] / nr
                score = min(kmin, -herm_err)
                if score < worst_r:
                    worst_r, where = score, p.imag
        ok_r = bool(W is not None and worst_r >= -1e-6)
        checks.append(Check("imaginary-axis poles: j * residue >= 0", ok_r, float(worst_r) if np.isfinite(worst_r) else None,
                            "min over lossless poles of lambda_min(herm(jR))/||R|| and -||skew(jR)||/||R||"
                            + (f"; worst at {where:.6g} rad/s" if where is not None else "")))
        if not ok_r:
            causes.append(f"wrong-sign lossless mode at {where:.6g} rad/s (residue j R not >= 0)" if where is not None
                          else "residues at imaginary-axis poles could not be computed")
    # a double pole at the origin is invisible to the frequency test too (G(jw) ~ -M2/w^2 is real):
    # NI needs M2 = lim_{s->0} s^2 G(s) Hermitian PSD (Xiong, Petersen, Lanzon 2010)
    if stable and origin:
        nzp = np.abs(poles)[np.abs(poles) > tol_re]
        eps_s = 1e-5 * (np.min(nzp) if nzp.size else 1.0)

        def s2G(x: float) -> np.ndarray:
            return x * x * (Cm @ np.linalg.solve(x * np.eye(n) - Am, Bm) + D)

        try:
            M2 = 2 * s2G(eps_s) - s2G(2 * eps_s)  # Richardson: removes the O(s) term
            nm = max(np.linalg.norm(M2, 2), 1e-300)
            m2 = np.linalg.eigvalsh(0.5 * (M2 + M2.T))
            big = nm > 1e-9 * np.linalg.norm(Cm) * np.linalg.norm(Bm)  # else no double pole at all
            ok2 = (not big) or (m2[0] >= -1e-6 * nm and np.linalg.norm(M2 - M2.T, 2) <= 1e-6 * nm)
        except np.linalg.LinAlgError:
            ok2, m2 = True, np.zeros(1)
        checks.append(Check("origin: lim s^2 G(s) >= 0", bool(ok2), float(m2[0]),
                            "double-pole coefficient at s = 0 (Richardson estimate at small real s)"))
        if not ok2:
            causes.append(f"double pole at the origin with negative coefficient (lim s^2 G(s) has eigenvalue {m2[0]:.4g})")
    if not stable:
        causes.append("unstable plant (a pole in the open right half-plane or a non-simple imaginary-axis pole)")

    # --- minimality: PBH rank test at every pole, in modal coordinates balanced per mode
    # (||B_k|| = ||C_k||, a scaling that the PBH ranks do not depend on), each pole's singular
    # value relative to |lambda| + ||B|| (resp. ||C||), so low and small modes are not penalized
    Bp, Cp = Bm.copy(), Cm.copy()
    for blk in blocks:
        idx = list(blk)
        nb, nc = np.linalg.norm(Bp[idx]), np.linalg.norm(Cp[:, idx])
        if nb > 0 and nc > 0:
            r = np.sqrt(nc / nb)
            Bp[idx] *= r
            Cp[:, idx] /= r
    worst_c = worst_o = np.inf
    for lam in poles:
        Mc = np.hstack([lam * np.eye(n) - Am, Bp])
        Mo = np.vstack([lam * np.eye(n) - Am, Cp])
        loc = abs(lam) + nAm * 1e-3
        worst_c = min(worst_c, np.linalg.svd(Mc, compute_uv=False)[-1] / (loc + np.linalg.norm(Bp, 2)))
        worst_o = min(worst_o, np.linalg.svd(Mo, compute_uv=False)[-1] / (loc + np.linalg.norm(Cp, 2)))
    pbh = float(min(worst_c, worst_o)) if n else 1.0
    tol_pbh = 1e3 * kappa * _EPS
    minimal = bool(pbh > tol_pbh)
    checks.append(Check("minimal", minimal, pbh,
                        f"PBH rank test at each pole in per-mode balanced modal coordinates: min sigma_min([sI-A, B]) "
                        f"= {worst_c:.3g}, [sI-A; C] = {worst_o:.3g} (relative; threshold {tol_pbh:.1g})"))

    # --- det A != 0
    amin = float(np.min(np.abs(poles))) if n else 0.0
    amax = float(np.max(np.abs(poles))) if n else 1.0
    det_ok = bool(n == 0 or amin > kappa * _EPS * amax)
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
    if det_ok and n:
        X = np.linalg.solve(A, B)
        G0 = D - C @ X
        tol_g0 = kappa * _EPS * np.linalg.cond(A) * nC * max(np.linalg.norm(X, 2), 1e-300) + 4 * _EPS * nD
        skew_g0 = float(np.linalg.norm(G0 - G0.T, 2) / 2)
        ok = skew_g0 <= tol_g0
        checks.append(Check("G(0) = G(0)^T", ok, skew_g0, f"||G0 - G0^T|| / 2 (round-off level {tol_g0:.2g})"))
        if not ok:
            causes.append(f"skew G(0) (||G0 - G0^T||/2 = {skew_g0:.3g})")
        e = np.linalg.eigvalsh(0.5 * (G0 + G0.T) - 0.5 * (D + D.T))
        ok = e[0] >= -tol_g0
        checks.append(Check("G(0) - D >= 0", bool(ok), float(e[0]), f"eig(sym(G0) - D) = {np.array2string(e, precision=6)}"))
        if not ok:
            causes.append("G(0) - D not positive semidefinite")
        Y2 = np.linalg.solve(A, X)
        M1 = C @ Y2
        M1 = M1 + M1.T
        e1 = np.linalg.eigvalsh(M1) if skew_g0 <= tol_g0 else None
        tol1 = kappa * _EPS * np.linalg.cond(A) ** 2 * nC * max(np.linalg.norm(Y2, 2), 1e-300)
        if e1 is not None:
            checks.append(Check("w -> 0: CA^-2B + (CA^-2B)^T >= 0", bool(e1[0] >= -tol1), float(e1[0]),
                                "first-order term of j(G - G*) at low frequency (necessary)"))
    else:
        checks.append(Check("G(0) = G(0)^T", True, None, "G(0) does not exist (poles at the origin); see the frequency test"))

    # --- CB + B^T C^T >= 0 and the next Markov terms on its null space
    CB = C @ B
    Q = CB + CB.T
    qe, qv = np.linalg.eigh(Q)
    tol_q = kappa * _EPS * nC * nB
    q_ok = qe[0] >= -tol_q
    checks.append(Check("CB + B^T C^T >= 0", bool(q_ok), float(qe[0]),
                        f"eig = {np.array2string(qe, precision=6)} (round-off level {tol_q:.2g})"))
    if not q_ok:
        causes.append(f"indefinite CB + B^T C^T (eigenvalue {qe[0]:.4g})")
    null = np.abs(qe) <= tol_q
    if q_ok and np.any(null):
        Nn, R = qv[:, null], qv[:, ~null]
        CAB = C @ A @ B
        K = CAB - CAB.T
        tol2 = kappa * _EPS * nC * nA * nB
        k_n = float(np.linalg.norm(Nn.T @ K @ Nn, 2))
        ok2 = k_n <= tol2
        checks.append(Check("w -> inf: CAB symmetric on null(CB + B^T C^T)", bool(ok2), k_n,
                            "||N^T (CAB - (CAB)^T) N|| (the 1/w^2 term, must vanish)"))
        if not ok2:
            causes.append("skew CAB on the null space of CB + B^T C^T (1/w^2 term at high frequency)")
        else:
            H3 = -(C @ A @ A @ B + (C @ A @ A @ B).T)
            M3 = Nn.T @ H3 @ Nn
            if R.shape[1]:
                L = R.T @ K @ Nn
                M3 = M3 - L.T @ np.linalg.solve(R.T @ Q @ R, L)
            e3 = np.linalg.eigvalsh(0.5 * (M3 + M3.T))
            tol3 = kappa * _EPS * nC * nA ** 2 * nB
            ok3 = e3[0] >= -tol3
            checks.append(Check("w -> inf: -(CA^2B + (CA^2B)^T) >= 0 on null(CB + B^T C^T)", bool(ok3), float(e3[0]),
                                "the 1/w^3 term on the null space (with the Schur correction of the 1/w^2 term)"))
            if not ok3:
                causes.append("1/w^3 Markov term negative on the null space of CB + B^T C^T")
    return Structure(tuple(checks), poles, stable, hurwitz, origin, tuple(axis_list), minimal, det_ok, G0,
                     skew_g0, qe, d_skew, tuple(causes))
