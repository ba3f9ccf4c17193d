"""Is a violation explained by the printing precision? Search an NI plant inside the box.

Convex formulation: keep A and C, let B move. With the Xiong form, B' = -A Y C^T is linear in Y,
so "exists Y > 0 with A Y + Y A^T <= -margin and |B' - B| <= tau dB entrywise" is an SDP in
(Y, tau); minimizing tau gives the smallest box (in precision units) that holds an NI plant of
this kind. The dual form does the same for C (C'^T = -P A^-1 B, P = Y^-1, linear in P). A strict
margin makes the found plant strictly NI, so it is robust to round-off. The plant found is then
rebuilt exactly (B' := -A Y C^T) and re-certified from scratch by the caller: full frequency test
and LMI. A skew D is replaced by its nearest symmetric matrix when that is inside the box (D enters
the NI conditions only through D = D^T). Perturbing A as well would be a bilinear problem; it is
not tried.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from higs_cli.ni.lmi import _solve, xiong_problem
from higs_cli.ni.scaling import Coordinates, modal_coordinates
from higs_cli.plant import Precision, StateSpace
from higs_cli.verdicts import PoleClass

MARGIN = 1e-6  # scaled Lyapunov margin: A Y + Y A^T <= -MARGIN |lambda| (mode-scaled)


@dataclass(frozen=True)
class NearbySearch:
    ss: StateSpace | None
    distance: float | None  # max |delta| / precision over the moved entries
    moved: str  # "B" or "C"
    detail: str


def _search(ss: StateSpace, co: Coordinates, dB: np.ndarray, dC: np.ndarray, iterations: int = 6):
    """Sequential convex search over (Y, dB, dC); returns (B', C', distance, status, steps).

    Step 0 moves B only (exactly convex). Steps k >= 1 linearize the bilinear term of
    B + dB + A Y (C_k + dC)^T = 0 around (Y_k, C_k): A Y C_k^T + A Y_k dC^T, minimize the box
    size tau, and update C. The final plant is rebuilt exactly with B' = -A Y C'^T.
    """
    import cvxpy as cp

    Ah, Bh, Ch0 = co.transform(ss.A, ss.B, ss.C)
    n, m = Bh.shape
    p = Ch0.shape[0]
    fb, fc = dB > 0, dC > 0
    Ck = ss.C.copy()
    Yk = None
    best = (None, None, np.inf, "not run", 0, None)
    for k in range(iterations + 1):
        # moves in precision units (u = delta / precision): the problem is then independent of the
        # units of B and C (a box of 5e-9 next to entries of 1e-3 is as well posed as one of 5e-3)
        uB = cp.Variable((n, m))
        uC = cp.Variable((p, n))
        dBv = cp.multiply(np.where(fb, dB, 0.0), uB)
        dCv = cp.multiply(np.where(fc, dC, 0.0), uC)
        tau = cp.Variable()
        box = [tau >= 0]
        box += [cp.abs(uB[fb]) <= tau] if np.any(fb) else []
        box += [uB[~fb] == 0] if not np.all(fb) else []
        Chk = Ck @ co.T
        if k == 0:
            extra = co.Tinv @ dBv
            box.append(uC == 0)
        else:
            off = np.where(fc, (Ck - ss.C) / np.where(fc, dC, 1.0), 0.0)
            box += [cp.abs(off[fc] + uC[fc]) <= tau] if np.any(fc) else []
            box += [uC[~fc] == 0] if not np.all(fc) else []
            Yhk = co.Tinv @ Yk @ co.Tinv.T
            extra = co.Tinv @ dBv + Ah @ Yhk @ (dCv @ co.T).T
        prob, Yget, y = xiong_problem(Ah, Bh, Chk, co.magnitudes, co.blocks, B_free=extra, box=box, margin=MARGIN)
        t = [v for v in prob.variables() if v.shape == () and v is not tau][0]
        prob = cp.Problem(cp.Minimize(tau), prob.constraints + [t >= MARGIN])
        status = _solve(prob)
        if y.value is None or uC.value is None:
            break
        Y = co.T @ Yget() @ co.T.T
        Yk = 0.5 * (Y + Y.T)
        Ck = Ck + dCv.value
        B_new = -ss.A @ Yk @ Ck.T  # exact NI-lemma equality for (A, B_new, Ck)
        db = np.max(np.abs(B_new - ss.B)[fb] / dB[fb], initial=0.0)
        dc = np.max(np.abs(Ck - ss.C)[fc] / dC[fc], initial=0.0)
        if np.any(np.abs(B_new - ss.B)[~fb] > 0) or np.any(np.abs(Ck - ss.C)[~fc] > 0):
            break
        dist = float(max(db, dc))
        if dist < best[2] - 1e-6:
            best = (B_new, Ck.copy(), dist, status, k, Yk)
        elif k > 0:
            break
    return best


def symmetric_D(D: np.ndarray, dD: np.ndarray) -> tuple[np.ndarray, float]:
    """The symmetric D' nearest to D in the weighted max-norm max |D' - D| / dD, and that distance.

    NI needs D = D^T and D enters j(G - G^*) only through its skew part, so symmetrizing is the
    whole move of D. Each pair meets at t = (D_ij dD_ji + D_ji dD_ij) / (dD_ij + dD_ji), at
    distance |D_ij - D_ji| / (dD_ij + dD_ji); a skew pair with no precision cannot move (inf).
    """
    Dn = D.astype(float).copy()
    dist = 0.0
    p = D.shape[0]
    for i in range(p):
        for j in range(i + 1, p):
            a, b, da, db = D[i, j], D[j, i], dD[i, j], dD[j, i]
            if a == b:
                continue
            if da + db <= 0:
                return D, np.inf
            t = (a * db + b * da) / (da + db)
            Dn[i, j] = Dn[j, i] = t
            dist = max(dist, abs(a - b) / (da + db))
    return Dn, dist


def search_nearby(ss: StateSpace, precision: Precision) -> NearbySearch:
    """Smallest move of B, C (and D to its nearest symmetric matrix) inside the precision box that
    gives an NI plant (A kept)."""
    D_new, dist_D = symmetric_D(ss.D, precision.dD) if ss.D.size else (ss.D, 0.0)
    if dist_D > 1.0:
        return NearbySearch(None, None, "", f"D - D^T is outside the precision of D "
                            f"({dist_D:.3g} x the precision): no NI plant with D = D^T in the box")
    co = modal_coordinates(ss.A, ss.B, ss.C)
    B_new, C_new, dist, status, steps, _ = _search(ss, co, precision.dB, precision.dC)
    if B_new is None:
        return NearbySearch(None, None, "", f"no NI plant found by moving B and C (solver: {status})")
    moved = "B" if steps == 0 else "B, C"
    kept = "A, D unchanged"
    if dist_D > 0:
        moved += ", D"
        kept = f"D symmetrized ({dist_D:.3g} x its precision), A unchanged"
    dist = max(dist, dist_D)
    return NearbySearch(StateSpace(ss.A, B_new, C_new, D_new), dist, moved,
                        f"{moved} moved by at most {dist:.3g} x the precision ({kept}; "
                        f"{steps + 1} convex step(s), solver {status})")


A_SEARCH_MAX_STATES = 20  # moving A has n^2 unknowns per convex step


def _search_with_A(ss: StateSpace, co: Coordinates, precision: Precision, Y0: np.ndarray, C0: np.ndarray,
                   iterations: int = 5):
    """Sequential convex search over (A, Y, C) from a start (Y0, C0), B' = -A' Y' C'^T exact.

    Each step linearizes the bilinear terms of B' = -A Y C^T and of the Lyapunov matrix A Y + Y A^T
    around the current (A_k, Y_k, C_k), with a trust region on dY, and minimizes the box size tau (in
    precision units over every moved entry of A, B and C). The plant is rebuilt exactly from
    (A', Y', C'); it is NI if the rebuilt Lyapunov matrix is <= 0, which the caller's re-certification
    decides. Returns (A', B', C', distance, status) or None."""
    import cvxpy as cp

    from higs_cli.ni.lmi import _solve

    A, B, C = ss.A, ss.B, ss.C
    dA, dB, dC = precision.dA, precision.dB, precision.dC
    n, m = B.shape
    p = C.shape[0]
    Ti = co.Tinv
    sc = np.diag(1.0 / np.sqrt(co.magnitudes))  # the Lyapunov matrix in mode-scaled coordinates
    fa, fb, fc = dA > 0, dB > 0, dC > 0
    unit = lambda d, f: np.where(f, d, 1.0)  # noqa: E731 - precision units, 1 where no box
    Ak, Yk, Ck = A.copy(), 0.5 * (Y0 + Y0.T), C0.copy()
    best = None
    for _ in range(iterations):
        uA, uC, tau = cp.Variable((n, n)), cp.Variable((p, n)), cp.Variable()
        dY = cp.Variable((n, n), symmetric=True)
        dAv, dCv = cp.multiply(np.where(fa, dA, 0.0), uA), cp.multiply(np.where(fc, dC, 0.0), uC)
        Bl = -(Ak @ Yk @ Ck.T + dAv @ Yk @ Ck.T + Ak @ dY @ Ck.T + Ak @ Yk @ dCv.T)
        L = Ak @ Yk + dAv @ Yk + Ak @ dY
        Lh = sc @ Ti @ L @ Ti.T @ sc
        Yh = Ti @ (Yk + dY) @ Ti.T
        ny = max(np.linalg.norm(Ti @ Yk @ Ti.T, 2), 1e-300)
        cons = [tau >= 0,
                cp.abs((Ak - A) / unit(dA, fa) + uA)[fa] <= tau if np.any(fa) else tau >= 0,
                cp.abs((Ck - C) / unit(dC, fc) + uC)[fc] <= tau if np.any(fc) else tau >= 0,
                cp.abs((Bl - B) / unit(dB, fb))[fb] <= tau if np.any(fb) else tau >= 0,
                (Lh + Lh.T) / 2 << -MARGIN * ny * np.eye(n), (Yh + Yh.T) / 2 >> 1e-3 * ny * np.eye(n),
                cp.norm(Ti @ dY @ Ti.T, "fro") <= 0.5 * ny]
        cons += [uA[~fa] == 0] if not np.all(fa) else []
        cons += [uC[~fc] == 0] if not np.all(fc) else []
        cons += [(Bl - B)[~fb] == 0] if not np.all(fb) else []
        status = _solve(cp.Problem(cp.Minimize(tau), cons))
        if uA.value is None or dY.value is None:
            break
        Ak = Ak + np.where(fa, dA, 0.0) * uA.value
        Ck = Ck + np.where(fc, dC, 0.0) * uC.value
        Yk = Yk + 0.5 * (dY.value + dY.value.T)
        Bn = -Ak @ Yk @ Ck.T
        dist = max(np.max(np.abs(Ak - A)[fa] / dA[fa], initial=0.0), np.max(np.abs(Bn - B)[fb] / dB[fb], initial=0.0),
                   np.max(np.abs(Ck - C)[fc] / dC[fc], initial=0.0))
        if np.any(np.abs(Bn - B)[~fb] > 0):
            break
        if best is None or dist < best[3] - 1e-6:
            best = (Ak.copy(), Bn, Ck.copy(), float(dist), status)
        else:
            break
    return best


def nearby_candidates(ss: StateSpace, precision: Precision):
    """The plants inside the box worth certifying, simplest first: D symmetrized alone (when D is the
    only skew part, moving B and C as well only adds solver error), then B and C moved
    (:func:`search_nearby`), then, when A has a box too, A, B and C moved together from there."""
    D_new, dist_D = symmetric_D(ss.D, precision.dD) if ss.D.size else (ss.D, 0.0)
    if 0.0 < dist_D <= 1.0:
        yield NearbySearch(StateSpace(ss.A, ss.B, ss.C, D_new), dist_D, "D",
                           f"D symmetrized ({dist_D:.3g} x its precision), A, B, C unchanged")
    yield search_nearby(ss, precision)
    if dist_D > 1.0 or not np.any(precision.dA > 0) or not 0 < ss.n_states <= A_SEARCH_MAX_STATES:
        return
    co = modal_coordinates(ss.A, ss.B, ss.C)
    *_, Y0 = _search(ss, co, precision.dB, precision.dC)
    if Y0 is None:
        return
    found = _search_with_A(ss, co, precision, Y0, ss.C)
    if found is None:
        return
    A_new, B_new, C_new, dist, status = found
    # the linearized steps leave A'Y' + Y'A'^T off by second-order terms; with A' and C' fixed, moving
    # B alone is exactly convex (step 0 of _search), so the final plant satisfies the NI lemma to the
    # solver's accuracy
    polished = StateSpace(A_new, ss.B, C_new, ss.D)
    Bp, _, dist_b, status_p, _, _ = _search(polished, modal_coordinates(A_new, ss.B, C_new), precision.dB,
                                            np.zeros_like(precision.dC), iterations=0)
    if Bp is not None:
        B_new, status = Bp, status_p
        dist = max(np.max(np.abs(A_new - ss.A)[precision.dA > 0] / precision.dA[precision.dA > 0], initial=0.0),
                   np.max(np.abs(C_new - ss.C)[precision.dC > 0] / precision.dC[precision.dC > 0], initial=0.0),
                   dist_b)
    dist = max(dist, dist_D)
    moved = "A, B, C" + (", D" if dist_D > 0 else "")
    parts = [f"{name} by {np.max(np.abs(new - old)[box > 0] / box[box > 0], initial=0.0):.3g}"
             for name, new, old, box in (("A", A_new, ss.A, precision.dA), ("B", B_new, ss.B, precision.dB),
                                         ("C", C_new, ss.C, precision.dC))]
    yield NearbySearch(StateSpace(A_new, B_new, C_new, D_new), dist, moved,
                       f"{moved} moved by at most {dist:.3g} x the precision ({', '.join(parts)} x their precision"
                       f"{f'; D symmetrized ({dist_D:.3g} x its precision)' if dist_D > 0 else ''}; A moved with "
                       f"B and C by sequential convex steps, solver {status})")


def _excluded_by_markov(ss: StateSpace, precision: Precision) -> list[str]:
    """The necessary high-frequency conditions that no plant in the box can meet (with the reason)."""
    from higs_cli.ni.checks import markov_radii

    out = []
    if ss.D.size:
        # j(D' - D'^T) = 0 is needed; the nearest symmetric D' is at symmetric_D's distance (> 1: outside)
        _, dist_D = symmetric_D(ss.D, precision.dD)
        if dist_D > 1.0:
            out.append(f"D - D^T is {dist_D:.3g} x what the precision of D can move it")
    if ss.n_states:
        aB, aC, dB, dC = np.abs(ss.B), np.abs(ss.C), precision.dB, precision.dC
        E = dC @ aB + aC @ dB + dC @ dB
        reach = float(np.linalg.norm(E + E.T, 2))
        Q = ss.C @ ss.B
        q = float(np.linalg.eigvalsh(Q + Q.T)[0])
        r0 = markov_radii(ss.A, ss.B, ss.C)[0]  # the computed eigenvalue's own round-off radius
        if q < -(reach + r0):  # a bound, not a first-order estimate: no safety factor needed
            out.append(f"lambda_min(CB + B^T C^T) = {q:.4g}, while the box moves it by at most {reach:.3g} "
                       "(|dC||B| + |C||dB| + |dC||dB|, both terms), so C'B' + B'^T C'^T >= 0 fails in the whole box")
    return out


def box_excludes_ni(ss: StateSpace, precision: Precision, bands, clusters=()) -> tuple[bool, str]:
    """Can no plant in the box be NI? True only when some violation exceeds twice what any
    perturbation inside the box moves it, to first order: a band's worst value of j(G - G*)
    against the box's effect on H at that frequency, or an unstable pole's real part against the
    box's effect on that eigenvalue (|y|^T dA |x| / |y^H x|); or, with a rigorous bound, when a
    necessary high-frequency condition fails in the whole box (D' = D'^T, C'B' + B'^T C'^T >= 0).
    Otherwise the search's failure proves nothing (it is not complete)."""
    from higs_cli.ni.bands import Evaluator
    from higs_cli.ni.poles import _balanced

    bounds = (precision.dA, precision.dB, precision.dC, precision.dD)
    ev = Evaluator(ss, np.linalg.eigvals(ss.A))
    why = []
    # necessary conditions, with rigorous bounds: NI needs D' = D'^T and C'B' + B'^T C'^T >= 0 (the w^0
    # and 1/w terms at high frequency). |C'B' - CB| <= |dC||B| + |C||dB| + |dC||dB| entrywise, and for a
    # nonnegative bound E, ||delta||_2 <= ||E||_2 (Weyl then bounds the eigenvalue's move)
    why.extend(_excluded_by_markov(ss, precision))
    for b in bands:
        if b.source != "model":
            continue
        w = b.at_rad_s if b.at_rad_s > 0 else 0.5 * (b.hi_outer if b.hi_outer else 1.0)
        rb = float(ev.data_radius(np.array([w]), bounds)[0])
        lam = ev.lam_min(w)
        if np.isfinite(lam) and -lam > 2.0 * rb:
            why.append(f"at {w:.6g} rad/s lambda_min = {lam:.4g}, while the box moves it by at most ~{rb:.3g}")
    unstable = [c for c in clusters if c.classification == PoleClass.UNSTABLE]
    if unstable:
        from scipy.linalg import eig

        Ab, d = _balanced(ss.A)
        dAb = precision.dA * d[None, :] / d[:, None]
        lam, VL, VR = eig(Ab, left=True, right=True)
        for c in unstable:
            for i in c.members:
                s = abs(VL[:, i].conj() @ VR[:, i])
                rb = float(np.abs(VL[:, i]) @ dAb @ np.abs(VR[:, i]) / max(s, 1e-300))
                if lam[i].real > 2.0 * rb:
                    why.append(f"pole {lam[i]:.6g} has Re > 0 beyond the box's reach ~{rb:.3g}")
    return bool(why), "; ".join(why)
