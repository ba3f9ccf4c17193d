"""A rigorous lower bound of lambda_min He Z(jw) over every member of a modal family and every w >= 0.

With the multipliers fixed, He Z(jw) = T + sum_k He M_k with M_k = (-T K + j w N) G_k(jw), and mode k's
term depends on w and its own scales (a_k, b_k, g_k) only. The entrywise hull of a sum of terms with
independent parameters is the sum of the terms' hulls (the separation argument, docs/families.md). Each
hull is enclosed by outward-rounded interval arithmetic (:mod:`higs_cli.family.interval`) over a
frequency interval times a subdivision of the mode's (a, b) box (g enters once, as a factor, so its
interval is exact). One channel: the lower end of the summed interval bounds He Z. Several: Weyl,
lambda_min(Hc + E) >= lambda_min(Hc) - ||E||_2 with ||E||_2 <= ||radius||_F. The frequency axis is
covered completely: [0, W] by intervals of w, [W, inf] by intervals of v = 1/w (the formulas in v are
finite at v = 0, where He Z -> T + N C B). Intervals whose bound is not positive are split (and their
parameter boxes subdivided further) until they are proved, a member is found at which He Z is not
positive definite, or the budget runs out (then nothing is claimed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from higs_cli.family import interval as iv

_EPS = np.finfo(float).eps
MAX_LEVEL = 6  # at most 2^6 x 2^6 sub-boxes of (a, b) per mode and frequency interval
CELLS_PER_BATCH = 4e5  # frequency intervals x sub-boxes evaluated at once (each array 3.2 MB)
MAX_BOXES = 2e6  # r-boxes of one refinement round (48 bytes each)


@dataclass(frozen=True)
class ModeHat:
    """One mode in normalized units (frequencies / w0)."""

    wn: float
    zeta: float
    R1: np.ndarray
    RJ: np.ndarray
    oscillatory: bool


@dataclass(frozen=True)
class BoundOutcome:
    proved: bool  # lambda_min He Z > tol for every member and every w in [0, inf]
    lower_bound: float  # min over the proved intervals (meaningful when proved)
    witness: tuple[np.ndarray, float, float] | None  # (params, w_hat, lambda_min) of the worst member seen
    refuted: bool  # the witness has lambda_min He Z <= -tol: these multipliers fail for that member
    intervals: int
    evaluations: int  # interval evaluations: frequency interval x sub-box (and x r-box for two channels)
    reason: str


def _entries(md: ModeHat, w, a, b, tail: bool, tk: np.ndarray, nu: np.ndarray):
    """Interval hulls of He M_k / g entries (i <= j): dict (i, j) -> (re, im)."""
    m = tk.size
    if md.oscillatory:
        W = iv.scale(a, md.wn)
        Z = iv.scale(b, md.zeta)
        S = iv.sqrt(iv.sub(iv.point(1.0), iv.sqr(Z)))
        p1, pJ = iv.mul(Z, W), iv.mul(W, S)
        if not tail:
            dr = iv.sub(iv.sqr(W), iv.sqr(w))
            di = iv.scale(iv.mul(iv.mul(Z, W), w), 2.0)
        else:  # w = 1/v: numerator and denominator times v^2
            dr = iv.sub(iv.mul(iv.sqr(w), iv.sqr(W)), iv.point(1.0))
            di = iv.scale(iv.mul(iv.mul(Z, W), w), 2.0)
            p1, pJ = iv.mul(p1, w), iv.mul(pJ, w)
        inv = iv.recip_pos(iv.add(iv.sqr(dr), iv.sqr(di)))
    else:
        p = iv.scale(a, md.wn)
        inv = iv.recip_pos(iv.add(iv.sqr(p), iv.sqr(w)) if not tail else iv.add(iv.mul(iv.sqr(p), iv.sqr(w)), iv.point(1.0)))
    G, X = {}, {}
    for i in range(m):
        for j in range(m):
            r1, rj = md.R1[i, j], md.RJ[i, j]
            if md.oscillatory:
                P = iv.add(iv.scale(p1, r1), iv.scale(pJ, rj))
                Q = iv.scale(w, r1) if not tail else iv.point(np.full_like(w[0], r1))
                re = iv.mul(iv.add(iv.mul(P, dr), iv.mul(Q, di)), inv)
                im = iv.mul(iv.sub(iv.mul(Q, dr), iv.mul(P, di)), inv)
            elif not tail:  # g r / (j w + p) = g r (p - j w) / (p^2 + w^2)
                re = iv.scale(iv.mul(p, inv), r1)
                im = iv.scale(iv.mul(w, inv), -r1)
            else:  # w G = g r / (j + p v) = g r (p v - j) / (p^2 v^2 + 1)
                re = iv.scale(iv.mul(iv.mul(p, w), inv), r1)
                im = iv.scale(inv, -r1)
            if not tail:  # (re, im) is G; X = w G
                G[i, j], X[i, j] = (re, im), (iv.mul(w, re), iv.mul(w, im))
            else:  # (re, im) is X = w G; G = v X
                X[i, j], G[i, j] = (re, im), (iv.mul(w, re), iv.mul(w, im))
    out = {}
    for i in range(m):
        for j in range(i, m):
            rm_ij = iv.sub(iv.scale(G[i, j][0], -tk[i]), iv.scale(X[i, j][1], nu[i]))
            rm_ji = iv.sub(iv.scale(G[j, i][0], -tk[j]), iv.scale(X[j, i][1], nu[j]))
            im_ij = iv.add(iv.scale(G[i, j][1], -tk[i]), iv.scale(X[i, j][0], nu[i]))
            im_ji = iv.add(iv.scale(G[j, i][1], -tk[j]), iv.scale(X[j, i][0], nu[j]))
            re = iv.scale(iv.add(rm_ij, rm_ji), 0.5)
            im = iv.scale(iv.sub(im_ij, im_ji), 0.5) if i != j else iv.point(np.zeros_like(re[0]))
            out[i, j] = (re, im)
    return out


def _subboxes(lo: float, hi: float, count: int) -> tuple[np.ndarray, np.ndarray]:
    e = np.linspace(lo, hi, count + 1) if hi > lo else np.array([lo, hi])
    return e[:-1], e[1:]


NEAR = 2.0  # damping is subdivided only for frequencies within a factor NEAR of a mode's frequency box


def _groups(modes, box, lo, hi, tail):
    """Split a batch of frequency intervals into groups of one shape: (is_tail, near per mode, mask).

    Far from its resonance a mode's term hardly depends on its damping (and within the proof any cover
    of the parameter box is valid), so there the damping interval stays one cell and only the frequency
    scale is subdivided: the sub-box count grows as 2^level instead of 4^level."""
    flags = np.zeros((lo.size, len(modes)), bool)
    for k, (md, bx) in enumerate(zip(modes, box)):
        flags[:, k] = ~tail & (hi >= md.wn * bx[0][0] / NEAR) & (lo <= md.wn * bx[0][1] * NEAR)
    for is_tail in (False, True):
        for key in np.unique(flags[tail == is_tail], axis=0):
            sel = (tail == is_tail) & np.all(flags == key, axis=1)
            if np.any(sel):
                yield is_tail, tuple(bool(x) for x in key), sel


def _graded(lo: float, hi: float, count: int, center: np.ndarray, eps: np.ndarray):
    """Per frequency interval, ``count`` cells covering [lo, hi] exactly (shared edges, the end points
    themselves), narrow (about ``eps``) near ``center`` and widening geometrically away from it: a mode's
    term varies fast only near its resonance, a_k omega_n = omega. Any cover keeps the bound valid."""
    if count == 1 or not hi > lo:
        return np.full((center.size, 1), lo), np.full((center.size, 1), hi)
    c = np.clip(center, lo, hi)[:, None]
    e_ = np.broadcast_to(np.asarray(eps, float), center.shape)[:, None]
    t0, t1 = np.arcsinh((lo - c) / e_), np.arcsinh((hi - c) / e_)
    e = c + e_ * np.sinh(t0 + (t1 - t0) * np.linspace(0.0, 1.0, count + 1)[None])
    e[:, 0], e[:, -1] = lo, hi
    e = np.clip(np.maximum.accumulate(e, axis=1), lo, hi)  # monotone despite round-off
    return e[:, :-1], e[:, 1:]


def member_he_z(modes: list[ModeHat], params: np.ndarray, w_hat: float, tau, k, nu_hat) -> float:
    """lambda_min He Z(j w_hat) of one member (float64; for the search, not for the proof)."""
    m = tau.size
    G = np.zeros((m, m), complex)
    for md, (a, b, g) in zip(modes, params) if np.isfinite(w_hat) else ():
        if md.oscillatory:
            wn, z = a * md.wn, b * md.zeta
            G += g * ((1j * w_hat + z * wn) * md.R1 + wn * np.sqrt(1 - z * z) * md.RJ) / (wn * wn - w_hat ** 2
                                                                                          + 2j * z * wn * w_hat)
        else:
            G += g * md.R1 / (1j * w_hat + a * md.wn)
    if np.isfinite(w_hat):
        M = (-np.diag(tau * k) + 1j * w_hat * np.diag(nu_hat)) @ G
    else:  # Z(inf) = T + N C B, C B = sum of g R1
        M = np.diag(nu_hat) @ sum(g * md.R1 for md, (_a, _b, g) in zip(modes, params)).astype(complex)
    H = np.diag(tau) + 0.5 * (M + M.conj().T)
    return float(np.linalg.eigvalsh(H)[0])


def lower_bound(modes: list[ModeHat], box: np.ndarray, tau: np.ndarray, k: np.ndarray, nu_hat: np.ndarray, *,
                tol: float, budget: float = 4e8) -> BoundOutcome:
    """Prove lambda_min He Z > tol over the family and [0, inf], or find a member where it fails.

    ``box[k] = ((a_lo, a_hi), (b_lo, b_hi), (g_lo, g_hi))`` per mode, normalized modes.
    """
    m = tau.size
    tk = tau * k
    a_hi = max(b[0][1] for b in box)
    W = 8.0 * max(1.0, a_hi * max(md.wn for md in modes))
    lows = [min(md.wn * b[0][0] for md, b in zip(modes, box))]
    pts = [np.array([0.0]), np.geomspace(1e-4 * lows[0], W, 300)]
    for md, b in zip(modes, box):
        pts.append(md.wn * np.array([b[0][0], b[0][1]]))
    e = np.unique(np.concatenate(pts))
    e = np.concatenate([e[e < W], [W]])  # [0, W] exactly, and v = 1/w in [0, up(1/W)] covers [W, inf]
    work = [(e[:-1], e[1:], np.zeros(e.size - 1, bool), 1),
            (np.array([0.0]), iv.up(np.array([1.0 / W])), np.ones(1, bool), 1)]
    best = (None, np.inf, np.inf)
    proved_min = np.inf
    n_int = evals = 0
    while work:
        lo, hi, tail, level = work.pop()
        n = 2 ** level
        fit = max(1, int(CELLS_PER_BATCH // (len(modes) * n * n)))  # bounded memory: a batch at a time
        if lo.size > fit:
            work.append((lo[fit:], hi[fit:], tail[fit:], level))
            lo, hi, tail = lo[:fit], hi[:fit], tail[:fit]
        for is_tail, near, sel in _groups(modes, box, lo, hi, tail):
            wl, wh = lo[sel], hi[sel]
            w = (wl[:, None], wh[:, None])
            tot_re = {(i, j): (np.zeros(wl.size), np.zeros(wl.size)) for i in range(m) for j in range(i, m)}
            tot_im = {kk: (np.zeros(wl.size), np.zeros(wl.size)) for kk in tot_re}
            worst_box, per_mode, centers = [], [], []
            for md, bx in zip(modes, box):
                na = n if bx[0][1] > bx[0][0] else 1
                nb = n if md.oscillatory and bx[1][1] > bx[1][0] and near[len(per_mode)] else 1
                if md.oscillatory and not is_tail:
                    eps = max(bx[1][0] * md.zeta, 1e-12) + (wh - wl) / (2 * md.wn)
                    al, ah = _graded(*bx[0], na, 0.5 * (wl + wh) / md.wn, eps)
                else:
                    al, ah = (np.broadcast_to(x, (wl.size, na)) for x in _subboxes(*bx[0], na))
                bl, bh = _subboxes(*bx[1], nb)
                A = (np.repeat(al, nb, axis=1), np.repeat(ah, nb, axis=1))
                Bb = (np.tile(bl, na)[None], np.tile(bh, na)[None])
                ent = _entries(md, w, A, Bb, is_tail, tk, nu_hat)
                evals += wl.size * na * nb
                g = (np.full(1, bx[2][0]), np.full(1, bx[2][1]))
                trace_lo = np.zeros((wl.size, na * nb))
                scaled = {}
                for kk, (re, im) in ent.items():
                    re, im = iv.mul(re, g), iv.mul(im, g)
                    scaled[kk] = (re, im)
                    if kk[0] == kk[1]:
                        trace_lo = trace_lo + re[0]
                    tot_re[kk] = iv.add(tot_re[kk], iv.hull(re, 1))
                    tot_im[kk] = iv.add(tot_im[kk], iv.hull(im, 1))
                per_mode.append(scaled)
                centers.append(np.stack(np.broadcast_arrays(0.5 * (A[0] + A[1]), 0.5 * (Bb[0] + Bb[1])), axis=2))
                j = np.argmin(trace_lo, axis=1)
                worst_box.append(centers[-1][np.arange(wl.size), j])
            if m == 2:
                lb, picks, bloch_work = _bloch_lower(per_mode, tau, tol, level + 1 if level < MAX_LEVEL else BLOCH_LEVEL,
                                                     budget - evals)
                evals += bloch_work
                worst_box = [c[np.arange(wl.size), pk] for c, pk in zip(centers, picks)]
            else:
                lb = _lambda_lower(tot_re, tot_im, tau, m)
            n_int += wl.size
            ok = lb > tol
            if np.any(ok):
                proved_min = min(proved_min, float(np.min(lb[ok])))
            bad = np.nonzero(~ok)[0]
            for i in bad:
                params = np.array([[ab[i, 0], ab[i, 1], bx[2][0]] for ab, bx in zip(worst_box, box)])
                cands = _gain_ends(params, box)
                wm = 0.5 * (wl[i] + wh[i])
                wpt = wm if not is_tail else (1.0 / wm if wm > 0 else np.inf)
                for pr in cands:
                    val = member_he_z(modes, pr, wpt, tau, k, nu_hat)
                    if val < best[2]:
                        best = (pr, float(wpt), val)
                if best[2] <= -tol:
                    return BoundOutcome(False, proved_min, best, True, n_int, evals,
                                        f"He Z is not positive definite for a member at w_hat = {best[1]:.6g}")
            if bad.size:
                if level >= MAX_LEVEL and np.any(wh[bad] - wl[bad] <= 1e-9 * np.maximum(wh[bad], 1e-300)):
                    return BoundOutcome(False, proved_min, best, False, n_int, evals,
                                        "the interval bound does not separate from zero (a tangency or the "
                                        "round-off level): nothing is proved either way")
                mid = 0.5 * (wl[bad] + wh[bad])
                work.append((np.concatenate([wl[bad], mid]), np.concatenate([mid, wh[bad]]),
                             np.full(2 * bad.size, is_tail), min(level + 1, MAX_LEVEL)))
            if evals > budget:
                return BoundOutcome(False, proved_min, best, False, n_int, evals,
                                    f"the interval bound did not decide within {budget:.3g} evaluations: "
                                    "nothing is proved either way")
    return BoundOutcome(True, proved_min, best, False, n_int, evals, "")


def _gain_ends(params: np.ndarray, box) -> list[np.ndarray]:
    """The witness candidates: the worst sub-box centers with each mode's gain at either end."""
    lo, hi = params.copy(), params.copy()
    lo[:, 2] = [b[2][0] for b in box]
    hi[:, 2] = [b[2][1] for b in box]
    return [lo, hi]


def _lambda_lower(tot_re, tot_im, tau, m: int) -> np.ndarray:
    if m == 1:
        return iv.add(tot_re[0, 0], iv.point(tau[0]))[0]
    nw = tot_re[0, 0][0].size
    Hc = np.zeros((nw, m, m), complex)
    R = np.zeros((nw, m, m))
    for (i, j), re in tot_re.items():
        im = tot_im[i, j]
        cr, ci = 0.5 * (re[0] + re[1]), 0.5 * (im[0] + im[1])
        rr = np.maximum(iv.up(re[1] - cr), iv.up(cr - re[0]))
        ri = np.maximum(iv.up(im[1] - ci), iv.up(ci - im[0]))
        if i == j:
            cr = cr + tau[i]
        Hc[:, i, j] = cr + 1j * ci
        Hc[:, j, i] = cr - 1j * ci
        R[:, i, j] = R[:, j, i] = np.sqrt(rr * rr + ri * ri)
    bad = ~np.all(np.isfinite(R.reshape(nw, -1)), axis=1) | ~np.all(np.isfinite(Hc.reshape(nw, -1)), axis=1)
    Hc[bad] = 0.0
    R[bad] = 0.0
    lam = np.linalg.eigvalsh(Hc)[:, 0]
    fro_c = np.sqrt(np.sum(np.abs(Hc) ** 2, axis=(1, 2)))
    fro_r = np.sqrt(np.sum(R * R, axis=(1, 2)))
    out = lam - fro_r * (1 + 4 * _EPS) - 16 * m * _EPS * fro_c
    out[bad] = -np.inf
    return out


BLOCH_LEVEL = 10  # r-boxes down to 2/2^10 per axis (at the finest parameter level only)


def _bloch_lower(per_mode, tau, tol, max_level: int = 7, budget: float = np.inf):
    """Two channels: lambda_min H = min over unit r in R^3 of t(H) + r . eta(H), eta = ((h11 - h22)/2, Re h12,
    -Im h12) (the Bloch form of v* H v). For a fixed r, v* He Z v is a real scalar and a sum over modes of
    terms with independent parameters, so its minimum over the family is the sum of the per-mode minima:
    the separation is exact for every r. The sphere is covered by boxes of r (a box's lower bound is valid
    for every point of it, inside the ball too, where the form is larger than its minimum on the sphere),
    refined where the bound fails. Returns the lower bound per frequency interval, per mode the index of
    the sub-box that attains the bound at the worst r-box (for the witness), and the work done (r-box
    times sub-box evaluations, counted against the budget)."""
    nw = per_mode[0][0, 0][0][0].shape[0]
    # octants of [-1, 1]^3
    e = np.array([[-1.0, 0.0], [0.0, 1.0]])
    oct_ = np.array([[e[i], e[j], e[k]] for i in range(2) for j in range(2) for k in range(2)])  # (8, 3, 2)
    wi = np.repeat(np.arange(nw), 8)
    boxes = np.tile(oct_, (nw, 1, 1))
    lb = np.full(nw, np.inf)
    picks = [np.zeros(nw, int) for _ in per_mode]
    worst_val = np.full(nw, np.inf)
    stacked = _stack_entries(per_mode)
    work = 0
    for level in range(1, max_level + 1):
        val = _bloch_eval(stacked, tau, wi, boxes)
        work += wi.size * stacked[-1][-1]
        order = np.argsort(val, kind="stable")
        first_w, first_i = np.unique(wi[order], return_index=True)
        best_i = order[first_i]  # per interval present: its r-box with the smallest bound this round
        upd = val[best_i] < worst_val[first_w]
        worst_val[first_w[upd]] = val[best_i[upd]]
        if np.any(upd):  # the worst r-box so far: its sub-boxes give the witness
            arg = _bloch_args(stacked, tau, wi[best_i[upd]], boxes[best_i[upd]])
            for k in range(len(per_mode)):
                picks[k][first_w[upd]] = arg[k]
        ok = val > tol
        np.minimum.at(lb, wi[ok], val[ok])
        bad = ~ok
        if not np.any(bad):
            break
        if level == max_level or work > budget or 8 * np.count_nonzero(bad) > MAX_BOXES:
            # not proved here: the caller splits the frequency interval (or stops at its budget)
            np.minimum.at(lb, wi[bad], val[bad])
            break
        wi, boxes = _split_boxes(wi[bad], boxes[bad])
    return lb, picks, work


def _split_boxes(wi, boxes):
    mid = 0.5 * (boxes[:, :, 0] + boxes[:, :, 1])
    kids = []
    for i in range(2):
        for j in range(2):
            for k in range(2):
                b = boxes.copy()
                for ax, half in enumerate((i, j, k)):
                    if half == 0:
                        b[:, ax, 1] = mid[:, ax]
                    else:
                        b[:, ax, 0] = mid[:, ax]
                kids.append(b)
    b = np.concatenate(kids)
    w = np.tile(wi, 8)
    dmin = np.where((b[:, :, 0] <= 0) & (b[:, :, 1] >= 0), 0.0, np.minimum(np.abs(b[:, :, 0]), np.abs(b[:, :, 1])))
    dmax = np.maximum(np.abs(b[:, :, 0]), np.abs(b[:, :, 1]))
    keep = (np.sum(dmin ** 2, axis=1) <= 1.0 + 1e-12) & (np.sum(dmax ** 2, axis=1) >= 1.0 - 1e-12)
    return w[keep], b[keep]


def _stack_entries(per_mode):
    """The entries the Bloch form needs, every mode's sub-boxes side by side (the kernel's layout), and
    per frequency interval whether all of them are finite below 1e300 (the kernel's contract; the other
    intervals are not proved)."""
    cols = [(ent[0, 0][0][0], ent[1, 1][0][0], ent[0, 1][0][0], ent[0, 1][0][1], ent[0, 1][1][0], ent[0, 1][1][1])
            for ent in per_mode]
    arrays = tuple(np.ascontiguousarray(np.concatenate([c[q] for c in cols], axis=1), dtype=float) for q in range(6))
    ok = np.all([np.all(np.abs(a) < 1e300, axis=1) for a in arrays], axis=0)  # NaN compares False: not ok
    arrays = tuple(np.where(ok[:, None], a, 0.0) for a in arrays)
    offsets = np.concatenate([[0], np.cumsum([c[0].shape[1] for c in cols])]).astype(np.int64)
    return arrays + (ok, offsets)


def _run_kernel(stacked, tau, wi, boxes, want_args: bool):
    from higs_cli.family.bloch_kernel import bloch_eval

    *arrays, ok, offsets = stacked
    order = np.argsort(wi, kind="stable")  # one frequency interval's rows at a time: they stay in cache
    wi = np.ascontiguousarray(wi[order], dtype=np.int64)
    total = np.empty(wi.size)
    args = np.full((offsets.size - 1, wi.size), 0 if want_args else -1, np.int64)
    bloch_eval(*arrays, offsets, np.ascontiguousarray(tau, dtype=float), wi,
               np.ascontiguousarray(boxes[order], dtype=float), total, args)
    total[~ok[wi]] = -np.inf
    out_t, out_a = np.empty_like(total), np.empty_like(args)
    out_t[order], out_a[:, order] = total, args
    return out_t, out_a


def _bloch_eval(stacked, tau, wi, boxes) -> np.ndarray:
    """Lower bound of v* He Z v over each (frequency interval wi, r-box) (the compiled kernel
    :func:`higs_cli.family.bloch_kernel.bloch_eval`)."""
    return _run_kernel(stacked, tau, wi, boxes, False)[0]


def _bloch_args(stacked, tau, wi, boxes) -> list:
    """Per mode, the sub-box attaining the bound of each given (frequency interval, r-box)."""
    return list(_run_kernel(stacked, tau, wi, boxes, True)[1])
