"""The generic back end of the sampled HIGS loop: one step rule, two kernels compiled once per install.

One sample ``k`` of the loop, period ``T`` (see :mod:`higs_cli.sim.discrete`):

    u_k      = sat(xh_{k-d}) + w_k                       (d = computation delay, samples)
    x_{k+1}  = Ad x_k + Bd u_k                            (exact ZOH plant)
    y_{k+1}  = C x_{k+1}
    xh_{k+1} = :func:`integrate_project` (xh_k, T omega_h, e_k, k_h e_{k+1})

Cascade (SISO): e1 = y, e2 = x1 (output of H1), u = x2; each stage integrates then projects.

:func:`integrate_project` and :func:`saturate` are the ONE definition of the controller update in
the engine (the generated accelerator of :mod:`higs_cli.sim.codegen_single` imports them); the C
emitter of ``higs codegen`` writes the same operations (docs/kernels.md):

    cand = xh + t_omega_h * e_prev          (t_omega_h = T * omega_h, rounded once: higs_cli.sim.sampled)
    b    = k_h * e                          (one rounded product)
    lo = b if b < 0 else 0;  hi = b if b > 0 else 0                  (higs_cli.sim.sampled.project)
    xh   = hi if cand > hi else (lo if cand < lo else cand)

Sums: sequential from 0.0, ``s = 0.0; s += a0 x0; s += a1 x1; ...``, then ``Bd u`` on the same
chain (``C x``, then ``D w`` in the open loop, likewise): the same order for every plant size and
every back end, and the C loop harness of ``higs codegen`` repeats it. (Pairwise sums shorten the
dependency chain of an unrolled kernel, but as runtime-size loops they ran 2.5x slower, measured;
and a running sum that starts at +0.0 is never -0.0, so zero padding adds nothing, not even a sign.)

Nothing is contracted to FMA (``fastmath=False`` everywhere): the same bits on every CPU.
Every ``FLUSH_EVERY`` samples, states below ``tiny`` (1e-290 of the divergence bound, far below
any round-off of the run) are set to 0: subnormal arithmetic is ~10x slower.

Both kernels are compiled for one explicit signature each (``cache=True``): on the first import
after install numba compiles them and writes its cache; every later process, and every plant
size, loads that machine code (no compilation per plant shape).
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

from higs_cli.sim import sampled

FLUSH_EVERY = 32
_opts = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")


# numba's cache of this module watches this file only: an installed wheel rewrites every file, but
# a change to sampled.project in a source checkout needs this file touched (or the cache cleared)
_project = njit(inline="always", fastmath=False)(sampled.project)


@njit(inline="always", fastmath=False)
def integrate_project(xh, t_omega_h, e_prev, b):
    """Integrate, then project onto the interval between 0 and ``b`` (:func:`higs_cli.sim.sampled.project`):
    (new state, projected onto a nonzero bound). The one definition of the HIGS update."""
    cand = xh + t_omega_h * e_prev
    v = _project(cand, b)
    return v, (v != cand) & (v != 0.0)


@njit(inline="always", fastmath=False)
def add_row(s, M, i, v):
    """``s + M[i, 0] v[0] + M[i, 1] v[1] + ...``, added in column order: the engine's one summation
    order (``C x``, ``Ad x`` then ``Bd u``, ``D w``), one rounded product and one rounded sum per term."""
    for j in range(M.shape[1]):
        s += M[i, j] * v[j]
    return s


@njit(inline="always", fastmath=False)
def saturate(x, limit):
    """Clip ``x`` to [-limit, limit]: t = -limit if -limit > x else x, then limit if limit < t else t."""
    t = -limit if -limit > x else x
    return limit if limit < t else t


_M2 = types.float64[:, :]
_V = types.float64[:]
SINGLE_SIG = types.Tuple((types.int64, types.int64, types.boolean))(
    _M2, _M2, _M2, _M2, _M2, types.int64, _V, _V, types.int64, _V, _V, types.float64,
    _M2, _M2, _M2, _M2, _M2, types.int8[:, :])


@njit([SINGLE_SIG], **_opts)
def loop_generic(Ad, Bd, C, D, w, ctype, k_h, t_omega_h, delay, limit, x0, ybound, X, Y, U, XH, E, M):
    """Run the loop for ``w.shape[0]`` samples (any plant size).

    Stores sample ``k`` into each of X, Y, U, XH (with the mode in M) and E (the HIGS inputs) that
    has rows; pass a 0 x 0 array for one not wanted.
    Returns (samples written, projections onto k_h e, diverged).
    """
    N = w.shape[0]
    n = Ad.shape[0]
    m = Bd.shape[1]
    p = C.shape[0]
    nh = k_h.size
    sx, sy, su, sh, se = X.shape[0] > 0, Y.shape[0] > 0, U.shape[0] > 0, XH.shape[0] > 0, E.shape[0] > 0
    x = x0.copy()
    xn = np.empty(n)
    xh = np.zeros(nh)
    mode = np.zeros(nh, np.int8)
    ring = np.zeros((delay + 1, m))
    u = np.empty(m)
    y = np.empty(p)
    yn = np.empty(p)
    wk = np.empty(m)
    for i in range(m):
        wk[i] = w[0, i]
    for i in range(p):
        y[i] = add_row(add_row(0.0, C, i, x), D, i, wk) if ctype == 0 else add_row(0.0, C, i, x)
    e1 = 0.0   # the cascade's second input (H1's output)
    events = 0
    tiny = 1e-290 * ybound if ybound < 1e200 else 0.0
    slot = 0
    for k in range(N):
        if k % FLUSH_EVERY == 0:
            for i in range(n):
                if abs(x[i]) < tiny:
                    x[i] = 0.0
            for i in range(nh):
                if abs(xh[i]) < tiny:
                    xh[i] = 0.0
        rd = slot + 1 if slot < delay else 0   # the output of `delay` samples ago
        if ctype == 1:
            for i in range(m):
                ring[slot, i] = saturate(xh[i], limit[i])
        elif ctype == 2:
            ring[slot, 0] = saturate(xh[1], limit[0])
        for i in range(m):
            u[i] = w[k, i] + (ring[rd, i] if ctype != 0 else 0.0)
        slot = rd
        if sx:
            for j in range(n):
                X[k, j] = x[j]
        if sy:
            for i in range(p):
                Y[k, i] = y[i]
        if su:
            for i in range(m):
                U[k, i] = u[i]
        if sh:
            for i in range(nh):
                XH[k, i] = xh[i]
                M[k, i] = mode[i]
        if se:
            if ctype == 2:
                E[k, 0] = y[0]
                E[k, 1] = e1
            else:
                for i in range(nh):
                    E[k, i] = y[i]
        for i in range(n):
            xn[i] = add_row(add_row(0.0, Ad, i, x), Bd, i, u)
        for i in range(n):
            x[i] = xn[i]
        bad = False
        if ctype == 0 and k + 1 < N:
            for j in range(m):
                wk[j] = w[k + 1, j]
        for i in range(p):
            s = add_row(0.0, C, i, x)
            if ctype == 0 and k + 1 < N:
                s = add_row(s, D, i, wk)
            yn[i] = s
            if not abs(s) <= ybound:  # also catches NaN
                bad = True
        if bad:
            return k + 1, events, True
        if ctype == 1:
            for i in range(nh):
                v, g = integrate_project(xh[i], t_omega_h[i], y[i], k_h[i] * yn[i])
                xh[i] = v
                mode[i] = g
                events += g
        elif ctype == 2:
            v1, g1 = integrate_project(xh[0], t_omega_h[0], y[0], k_h[0] * yn[0])
            v2, g2 = integrate_project(xh[1], t_omega_h[1], xh[0], k_h[1] * v1)
            xh[0] = v1
            xh[1] = v2
            mode[0] = g1
            mode[1] = g2
            events += g1 + g2
            e1 = v1
        for i in range(p):
            y[i] = yn[i]
    return N, events, False


_M3 = types.float64[:, :, :]
SWEEP_SIG = types.void(_M2, _M2, _M2, _M2, types.int64, types.int64, _M2, _M2, _V, _V, types.int64[:],
                       _M3, _M3, _M3, types.float64, types.float64,
                       _M2, _M2, _M2, _M2, types.boolean[:], types.boolean[:, :])
ROWS = 4   # output rows per lane loop of the sweep's products (coefficients held in registers)


@njit([SWEEP_SIG], **_opts)
def sweep_chunk(Ad, Bd, C, w, ctype, delay, K, t_omega_h_lanes, limit, x0, seg, lev, band, sgn, ybound, T,
                o_settle, o_over, o_iae, o_peak, o_div, o_settled):
    """L runs of one loop in lock step (any plant size), metrics on the fly, nothing stored.

    ``K``, ``t_omega_h_lanes``: (c, L) gains and T omega_h of the lanes; ``lev``/``band``/``sgn``: (S, p, L)
    per segment (``seg``: S + 1 start indices); outputs per lane (L, p). ``sgn`` is
    sign(step)/|step| * 100 (``sgn * (y - level)`` is the overshoot in %), 0 for a segment
    without an edge; ``band < 0``: settling not measured.

    Layout: one row of L lanes per state, input and output (structure of arrays, lane index
    innermost), so every lane loop is a straight vector loop. The plant update is one product
    ``[Ad Bd] [x; u]`` and the output ``C x``, each as tiles of ``ROWS`` rows by two columns per
    lane loop (the coefficients in registers), each sum from 0.0 in the column order of
    :func:`loop_generic`; an odd state or input count is padded by a zero column, which adds an
    exact +0.0 to a sum that is never -0.0. Each lane's y is the single run's bit for bit, so its
    metrics are those of the single run's samples.
    """
    L = K.shape[1]
    n = Ad.shape[0]
    m = Bd.shape[1]
    p = C.shape[0]
    c = K.shape[0]
    ne, me = n + (n & 1), m + (m & 1)
    nz = ne + me                      # rows of z = [x; 0; u; 0]
    nb = -(-n // ROWS)                # row tiles of the plant update
    pb = -(-p // ROWS)                # row tiles of the output
    P = np.zeros((nb * ROWS, nz))     # [Ad 0 Bd 0], zero padded
    for i in range(n):
        for j in range(n):
            P[i, j] = Ad[i, j]
        for j in range(m):
            P[i, ne + j] = Bd[i, j]
    Q = np.zeros((pb * ROWS, ne))     # [C 0]
    for i in range(p):
        for j in range(n):
            Q[i, j] = C[i, j]
    # z and zn: this sample's [x; u] and the next one's x (the product writes whole tiles into zn:
    # zeros from P's zero rows, or a diverged lane's own NaN; the u rows are written anew each sample)
    z = np.zeros((max(nz, nb * ROWS), L))
    zn = np.zeros((max(nz, nb * ROWS), L))
    y = np.zeros((pb * ROWS, L))
    yn = np.zeros((pb * ROWS, L))
    xh = np.zeros((c, L))
    kh = np.empty((c, L))
    t_omega_h = np.empty((c, L))
    ring = np.zeros((delay + 1, m, L))
    lv = np.empty((p, L))
    bd = np.empty((p, L))
    sg = np.empty((p, L))
    last = np.empty((p, L))
    iae = np.zeros((p, L))
    peak = np.zeros((p, L))
    over = np.zeros((p, L))
    ok = np.ones(L)
    settle = np.zeros((p, L))
    settled = np.ones((p, L), np.bool_)
    tiny = 1e-290 * ybound if ybound < 1e200 else 0.0
    for i in range(c):
        for l in range(L):
            kh[i, l] = K[i, l]
            t_omega_h[i, l] = t_omega_h_lanes[i, l]
    for i in range(n):
        for l in range(L):
            z[i, l] = x0[i]
    for i in range(p):
        y0 = add_row(0.0, C, i, x0)
        for l in range(L):
            y[i, l] = y0
    slot = 0
    for si in range(seg.size - 1):
        k0 = seg[si]
        k1 = seg[si + 1]
        for i in range(p):
            for l in range(L):
                lv[i, l] = lev[si, i, l]
                bd[i, l] = band[si, i, l]
                sg[i, l] = sgn[si, i, l]
                last[i, l] = k0 - 1.0
        for k in range(k0, k1):
            if k % FLUSH_EVERY == 0:
                for i in range(n):
                    for l in range(L):
                        z[i, l] = 0.0 if abs(z[i, l]) < tiny else z[i, l]
                for i in range(c):
                    for l in range(L):
                        xh[i, l] = 0.0 if abs(xh[i, l]) < tiny else xh[i, l]
            kf = float(k)
            for i in range(p):   # metrics of sample k
                for l in range(L):
                    yv = y[i, l]
                    dev = yv - lv[i, l]
                    a = abs(dev)
                    iae[i, l] += a * T
                    last[i, l] = kf if a > bd[i, l] else last[i, l]
                    ov = sg[i, l] * dev
                    over[i, l] = ov if ov > over[i, l] else over[i, l]
                    pk = abs(yv)
                    peak[i, l] = pk if pk > peak[i, l] else peak[i, l]
                    ok[l] = ok[l] if pk <= ybound else 0.0
            rd = slot + 1 if slot < delay else 0
            for i in range(m):
                src = i if ctype == 1 else 1
                lim = limit[i]
                wi = w[k, i]
                for l in range(L):
                    ring[slot, i, l] = saturate(xh[src, l], lim)
                    z[ne + i, l] = wi + ring[rd, i, l]   # rd == slot without delay: this very value
            slot = rd
            for q in range(2):   # zn = P z, then yn = Q zn (its x rows)
                M = P if q == 0 else Q
                src_rows = z if q == 0 else zn
                out = zn if q == 0 else yn
                for ib in range(nb if q == 0 else pb):
                    r = ib * ROWS
                    half = (n if q == 0 else p) - r <= 2   # a last tile of at most 2 real rows
                    for j in range(0, M.shape[1], 2):
                        f00, f01 = M[r, j], M[r, j + 1]
                        f10, f11 = M[r + 1, j], M[r + 1, j + 1]
                        f20, f21 = M[r + 2, j], M[r + 2, j + 1]
                        f30, f31 = M[r + 3, j], M[r + 3, j + 1]
                        if half:   # rows r, r + 1 only: the others are padding (never read) or u rows
                            if j == 0:
                                for l in range(L):
                                    v0 = src_rows[0, l]
                                    v1 = src_rows[1, l]
                                    out[r, l] = (0.0 + f00 * v0) + f01 * v1
                                    out[r + 1, l] = (0.0 + f10 * v0) + f11 * v1
                            else:
                                for l in range(L):
                                    v0 = src_rows[j, l]
                                    v1 = src_rows[j + 1, l]
                                    out[r, l] = (out[r, l] + f00 * v0) + f01 * v1
                                    out[r + 1, l] = (out[r + 1, l] + f10 * v0) + f11 * v1
                        elif j == 0:   # the sums start at 0.0
                            for l in range(L):
                                v0 = src_rows[0, l]
                                v1 = src_rows[1, l]
                                out[r, l] = (0.0 + f00 * v0) + f01 * v1
                                out[r + 1, l] = (0.0 + f10 * v0) + f11 * v1
                                out[r + 2, l] = (0.0 + f20 * v0) + f21 * v1
                                out[r + 3, l] = (0.0 + f30 * v0) + f31 * v1
                        else:
                            for l in range(L):
                                v0 = src_rows[j, l]
                                v1 = src_rows[j + 1, l]
                                out[r, l] = (out[r, l] + f00 * v0) + f01 * v1
                                out[r + 1, l] = (out[r + 1, l] + f10 * v0) + f11 * v1
                                out[r + 2, l] = (out[r + 2, l] + f20 * v0) + f21 * v1
                                out[r + 3, l] = (out[r + 3, l] + f30 * v0) + f31 * v1
            if ctype == 1:
                for i in range(c):
                    for l in range(L):
                        xh[i, l] = integrate_project(xh[i, l], t_omega_h[i, l], y[i, l], kh[i, l] * yn[i, l])[0]
            else:
                for l in range(L):
                    v1 = integrate_project(xh[0, l], t_omega_h[0, l], y[0, l], kh[0, l] * yn[0, l])[0]
                    xh[1, l] = integrate_project(xh[1, l], t_omega_h[1, l], xh[0, l], kh[1, l] * v1)[0]
                    xh[0, l] = v1
            z, zn = zn, z
            y, yn = yn, y
        for i in range(p):
            for l in range(L):
                if bd[i, l] >= 0.0:
                    st = (last[i, l] + 1.0 - k0) * T
                    settle[i, l] = max(settle[i, l], st)
                    if last[i, l] >= k1 - 1:
                        settled[i, l] = False
    for l in range(L):
        good = ok[l] != 0.0
        for i in range(p):
            good = good and abs(y[i, l]) <= ybound
        o_div[l] = not good
        for i in range(p):
            o_settle[l, i] = settle[i, l]
            o_over[l, i] = over[i, l]
            o_iae[l, i] = iae[i, l]
            o_peak[l, i] = peak[i, l]
            o_settled[l, i] = settled[i, l]
