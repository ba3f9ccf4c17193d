"""The parallel batch kernel: many HIGS parameter sets on one plant, metrics on the fly.

Runs are grouped in chunks of ``lanes`` runs (:func:`lanes_for`); a chunk's runs advance in lock
step with the lane index innermost, so the compiler vectorizes across runs (one run is a serial
dependency chain; many independent runs are not). A thread pool spreads the chunks over the cores
(the kernels release the GIL). Every plant runs a kernel generated for its shape
(:mod:`higs_cli.sim.codegen_kernels`: unrolled up to 16 states, register-blocked above); this module
keeps the loop kernel :func:`_chunk` (any size), the reference the tests compare them with. No trajectory is stored:
per segment (between input edges) the kernel tracks the last sample outside the 2 % band around
the segment's settled level, the overshoot past it, and the integral of |y - level|.
The update equations per run are those of :mod:`higs_cli.sim.kernels` (summation order may differ,
so results agree with single runs to round-off; the tests compare them).
"""

from __future__ import annotations

import numpy as np
from numba import njit

LANES = 32          # lanes per chunk for large sweeps (wider amortizes the per-sample loop cost)
LANES_SMALL = 8     # for sweeps of fewer than 4 * LANES runs (less padding)
CONTRACT = False    # no FMA contraction in the generated kernels: same bits on every CPU (costs ~0 %)
BLOCKED_LANES = 8   # lane width of the register-blocked kernels (large plants): the rows stay in L1


def lanes_for(runs: int) -> int:
    """Chunk width for a sweep of ``runs`` runs."""
    return LANES if runs >= 4 * LANES else LANES_SMALL


def kernel_lanes(n: int, lanes: int) -> int:
    """Lane width of the chunk kernel :func:`run_sweep` compiles for ``n`` states and chunks of
    ``lanes`` runs (the register-blocked kernels of large plants: ``BLOCKED_LANES``)."""
    from higs_cli.sim import codegen_kernels as cg

    return BLOCKED_LANES if cg.kernel_kind(n) == "blocked" and lanes % BLOCKED_LANES == 0 else lanes


@njit(cache=True, nogil=True, fastmath=False)  # same bits on every CPU
def _chunk(Ad, Bd, C, bw, ctype, K, TOm, delay, limit, x0, seg, lev, band, sgn, ybound, T,
           o_settle, o_over, o_iae, o_peak, o_div, o_settled):
    """One chunk of L runs (K, TOm: (c, L); lev/band/sgn: (S, p, L); outputs per lane).

    ``sgn`` is sign(step)/|step| * 100 (so ``sgn * (y - level)`` is the overshoot in %), 0 for a
    segment without an edge; ``band < 0`` marks a segment whose settling time is not measured.
    """
    L = K.shape[1]
    n = Ad.shape[0]
    m = Bd.shape[1]
    p = C.shape[0]
    c = K.shape[0]
    x = np.empty((n, L))
    xn = np.empty((n, L))
    y = np.empty((p, L))
    yn = np.empty((p, L))
    xh = np.zeros((c, L))
    e = np.zeros((c, L))
    uu = np.empty((m, L))
    ring = np.zeros((delay + 1, m, L))
    last = np.empty((p, L))
    iae = np.zeros((p, L))
    peak = np.zeros((p, L))
    over = np.zeros((p, L))
    settle = np.zeros((p, L))
    settled = np.ones((p, L), np.bool_)
    div = np.zeros(L, np.bool_)
    tiny = 1e-290 * ybound if ybound < 1e200 else 0.0
    for i in range(n):
        for l in range(L):
            x[i, l] = x0[i]
    for i in range(p):
        for l in range(L):
            s = 0.0
            for j in range(n):
                s += C[i, j] * x0[j]
            y[i, l] = s
    for l in range(L):
        e[0, l] = y[0, l]
        if ctype == 1:
            for i in range(1, c):
                e[i, l] = y[i, l]
    S = seg.size - 1
    for si in range(S):
        k0 = seg[si]
        k1 = seg[si + 1]
        for i in range(p):
            for l in range(L):
                last[i, l] = k0 - 1.0
        for k in range(k0, k1):
            if k % 32 == 0:  # keep decayed states out of slow subnormal arithmetic (see kernels.py)
                for l in range(L):
                    for i in range(n):
                        if abs(x[i, l]) < tiny:
                            x[i, l] = 0.0
                    for i in range(c):
                        if abs(xh[i, l]) < tiny:
                            xh[i, l] = 0.0
            # metrics on sample k
            for i in range(p):
                for l in range(L):
                    dev = y[i, l] - lev[si, i, l]
                    a = abs(dev)
                    iae[i, l] += a * T
                    if a > band[si, i, l]:
                        last[i, l] = k
                    over[i, l] = max(over[i, l], sgn[si, i, l] * dev)
                    peak[i, l] = max(peak[i, l], abs(y[i, l]))
            slot = k % (delay + 1)
            rd = (k + 1) % (delay + 1)
            if ctype == 1:
                for i in range(m):
                    for l in range(L):
                        ring[slot, i, l] = min(max(xh[i, l], -limit[i]), limit[i])
            else:
                for l in range(L):
                    ring[slot, 0, l] = min(max(xh[1, l], -limit[0]), limit[0])
            for i in range(m):
                for l in range(L):
                    uu[i, l] = ring[rd, i, l]
            for i in range(n):
                for l in range(L):
                    xn[i, l] = bw[k, i]
                for j in range(n):
                    a_ij = Ad[i, j]
                    for l in range(L):
                        xn[i, l] += a_ij * x[j, l]
                for j in range(m):
                    b_ij = Bd[i, j]
                    for l in range(L):
                        xn[i, l] += b_ij * uu[j, l]
            for i in range(p):
                for l in range(L):
                    yn[i, l] = 0.0
                for j in range(n):
                    c_ij = C[i, j]
                    for l in range(L):
                        yn[i, l] += c_ij * xn[j, l]
            for l in range(L):
                ok = True
                for i in range(p):
                    ok = ok and abs(yn[i, l]) <= ybound
                if not ok:
                    div[l] = True
                    for i in range(n):
                        xn[i, l] = 0.0
                    for i in range(p):
                        yn[i, l] = 0.0
                    for i in range(c):
                        xh[i, l] = 0.0
                        e[i, l] = 0.0
            if ctype == 1:
                for i in range(c):
                    for l in range(L):
                        b = K[i, l] * yn[i, l]
                        cand = xh[i, l] + TOm[i, l] * e[i, l]
                        xh[i, l] = min(max(cand, min(0.0, b)), max(0.0, b))
                        e[i, l] = yn[i, l]
            else:
                for l in range(L):
                    b1 = K[0, l] * yn[0, l]
                    v1 = min(max(xh[0, l] + TOm[0, l] * e[0, l], min(0.0, b1)), max(0.0, b1))
                    b2 = K[1, l] * v1
                    v2 = min(max(xh[1, l] + TOm[1, l] * xh[0, l], min(0.0, b2)), max(0.0, b2))
                    xh[0, l] = v1
                    xh[1, l] = v2
                    e[0, l] = yn[0, l]
                    e[1, l] = v1
            for i in range(n):
                for l in range(L):
                    x[i, l] = xn[i, l]
            for i in range(p):
                for l in range(L):
                    y[i, l] = yn[i, l]
        for i in range(p):
            for l in range(L):
                if band[si, i, l] >= 0.0:
                    st = (last[i, l] + 1.0 - k0) * T
                    settle[i, l] = max(settle[i, l], st)
                    if last[i, l] >= k1 - 1:
                        settled[i, l] = False
    for l in range(L):
        o_div[l] = div[l]
        for i in range(p):
            o_settle[l, i] = settle[i, l]
            o_over[l, i] = over[i, l]
            o_iae[l, i] = iae[i, l]
            o_peak[l, i] = peak[i, l]
            o_settled[l, i] = settled[i, l]


@njit(cache=True, nogil=True, fastmath=False)  # same bits on every CPU
def _chunk_n4m2(Ad, Bd, C, bw, K, TOm, limit, x0, seg, lev, band, sgn, ybound, T,
                o_settle, o_over, o_iae, o_peak, o_div, o_settled):
    """:func:`_chunk` specialized to 4 states, 2 channels, multi-HIGS, no delay.

    All per-lane data live in the rows of one 2-D array ``st`` (lane index last), and each
    sample runs two branch-free lane loops (metrics, then dynamics): this is the shape LLVM
    vectorizes. Divergence is checked at segment ends (a diverging lane only affects itself).
    Rows: 0-3 x, 4-5 y, 6-7 xh, 8-9 iae, 10-11 last index outside the band, 12-13 overshoot,
    14-15 peak, 16-17 k_h, 18-19 T omega_h, 20-21 level, 22-23 band, 24-25 sgn.
    """
    L = K.shape[1]
    a00, a01, a02, a03 = Ad[0, 0], Ad[0, 1], Ad[0, 2], Ad[0, 3]
    a10, a11, a12, a13 = Ad[1, 0], Ad[1, 1], Ad[1, 2], Ad[1, 3]
    a20, a21, a22, a23 = Ad[2, 0], Ad[2, 1], Ad[2, 2], Ad[2, 3]
    a30, a31, a32, a33 = Ad[3, 0], Ad[3, 1], Ad[3, 2], Ad[3, 3]
    b00, b01, b10, b11 = Bd[0, 0], Bd[0, 1], Bd[1, 0], Bd[1, 1]
    b20, b21, b30, b31 = Bd[2, 0], Bd[2, 1], Bd[3, 0], Bd[3, 1]
    c00, c01, c02, c03 = C[0, 0], C[0, 1], C[0, 2], C[0, 3]
    c10, c11, c12, c13 = C[1, 0], C[1, 1], C[1, 2], C[1, 3]
    l0, l1 = limit[0], limit[1]
    st = np.zeros((26, L))
    tiny = 1e-290 * ybound if ybound < 1e200 else 0.0
    settle = np.zeros((2, L))
    settled = np.ones((2, L), np.bool_)
    div = np.zeros(L, np.bool_)
    y00 = c00 * x0[0] + c01 * x0[1] + c02 * x0[2] + c03 * x0[3]
    y01 = c10 * x0[0] + c11 * x0[1] + c12 * x0[2] + c13 * x0[3]
    for l in range(L):
        for i in range(4):
            st[i, l] = x0[i]
        st[4, l] = y00
        st[5, l] = y01
        for i in range(2):
            st[16 + i, l] = K[i, l]
            st[18 + i, l] = TOm[i, l]
    S = seg.size - 1
    for si in range(S):
        ks = seg[si]
        ke = seg[si + 1]
        for l in range(L):
            for i in range(2):
                st[10 + i, l] = ks - 1.0
                st[20 + i, l] = lev[si, i, l]
                st[22 + i, l] = band[si, i, l]
                st[24 + i, l] = sgn[si, i, l]
        for k in range(ks, ke):
            if k % 32 == 0:  # keep decayed states out of slow subnormal arithmetic (see kernels.py)
                for r in range(8):
                    for l in range(L):
                        if abs(st[r, l]) < tiny:
                            st[r, l] = 0.0
            w0, w1, w2, w3 = bw[k, 0], bw[k, 1], bw[k, 2], bw[k, 3]
            kf1 = k + 1.0
            for l in range(L):
                y0 = st[4, l]
                y1 = st[5, l]
                d0 = y0 - st[20, l]
                d1 = y1 - st[21, l]
                a0 = abs(d0)
                a1 = abs(d1)
                st[8, l] += a0 * T
                st[9, l] += a1 * T
                st[10, l] = max(st[10, l], (a0 > st[22, l]) * kf1 - 1.0)
                st[11, l] = max(st[11, l], (a1 > st[23, l]) * kf1 - 1.0)
                st[12, l] = max(st[12, l], st[24, l] * d0)
                st[13, l] = max(st[13, l], st[25, l] * d1)
                st[14, l] = max(st[14, l], abs(y0))
                st[15, l] = max(st[15, l], abs(y1))
            for l in range(L):
                x_0 = st[0, l]
                x_1 = st[1, l]
                x_2 = st[2, l]
                x_3 = st[3, l]
                y0 = st[4, l]
                y1 = st[5, l]
                h0 = st[6, l]
                h1 = st[7, l]
                u0 = min(max(h0, -l0), l0)
                u1 = min(max(h1, -l1), l1)
                n0 = (a00 * x_0 + a01 * x_1) + (a02 * x_2 + a03 * x_3) + (b00 * u0 + b01 * u1 + w0)
                n1 = (a10 * x_0 + a11 * x_1) + (a12 * x_2 + a13 * x_3) + (b10 * u0 + b11 * u1 + w1)
                n2 = (a20 * x_0 + a21 * x_1) + (a22 * x_2 + a23 * x_3) + (b20 * u0 + b21 * u1 + w2)
                n3 = (a30 * x_0 + a31 * x_1) + (a32 * x_2 + a33 * x_3) + (b30 * u0 + b31 * u1 + w3)
                z0 = (c00 * n0 + c01 * n1) + (c02 * n2 + c03 * n3)
                z1 = (c10 * n0 + c11 * n1) + (c12 * n2 + c13 * n3)
                q0 = st[16, l] * z0
                q1 = st[17, l] * z1
                st[6, l] = min(max(h0 + st[18, l] * y0, min(0.0, q0)), max(0.0, q0))
                st[7, l] = min(max(h1 + st[19, l] * y1, min(0.0, q1)), max(0.0, q1))
                st[0, l] = n0
                st[1, l] = n1
                st[2, l] = n2
                st[3, l] = n3
                st[4, l] = z0
                st[5, l] = z1
        for l in range(L):
            if not (abs(st[4, l]) <= ybound and abs(st[5, l]) <= ybound):
                div[l] = True
            for i in range(2):
                if band[si, i, l] >= 0.0:
                    settle[i, l] = max(settle[i, l], (st[10 + i, l] + 1.0 - ks) * T)
                    if st[10 + i, l] >= ke - 1:
                        settled[i, l] = False
    for l in range(L):
        o_div[l] = div[l]
        for i in range(2):
            o_settle[l, i] = settle[i, l]
            o_over[l, i] = st[12 + i, l]
            o_iae[l, i] = st[8 + i, l]
            o_peak[l, i] = st[14 + i, l]
            o_settled[l, i] = settled[i, l]


def run_sweep(Ad, Bd, C, bw, ctype, K, TOm, delay, limit, x0, seg, lev, band, sgn, ybound, T,
              o_settle, o_over, o_iae, o_peak, o_div, o_settled, lanes, threads):
    """All runs: K, TOm (R, c); lev, band, sgn (R, S, p); R a multiple of ``lanes``.

    The chunk kernels release the GIL (``nogil``), so a plain thread pool spreads the chunks over
    the cores. This replaces a ``parallel=True``/``prange`` kernel: same speed, but it compiles in
    a fraction of the time, which is what a first `higs design` after install waits for.
    Every plant runs a chunk kernel generated for its shape (:mod:`higs_cli.sim.codegen_kernels`):
    fully unrolled up to ``MAX_STATES`` states, register-blocked above; the blocked kernel is
    compiled for ``BLOCKED_LANES`` lanes only (fastest on the measured sizes, one compile for
    every sweep width), so a chunk of ``lanes`` runs is cut into chunks of that width.
    """
    from concurrent.futures import ThreadPoolExecutor

    from higs_cli.sim import codegen_kernels as cg

    n, m, p = Ad.shape[0], Bd.shape[1], C.shape[0]
    lanes = kernel_lanes(n, lanes)
    gen = cg.chunk_kernel(n, m, p, ctype, delay, lanes, CONTRACT)
    B = cg.block_len(p, lanes)

    def chunk(ch):
        r0, r1 = ch * lanes, (ch + 1) * lanes
        Kc = np.ascontiguousarray(K[r0:r1].T)
        Tc = np.ascontiguousarray(TOm[r0:r1].T)
        lv = np.ascontiguousarray(lev[r0:r1].transpose(1, 2, 0))
        bd = np.ascontiguousarray(band[r0:r1].transpose(1, 2, 0))
        sg = np.ascontiguousarray(sgn[r0:r1].transpose(1, 2, 0))
        outs = (o_settle[r0:r1], o_over[r0:r1], o_iae[r0:r1], o_peak[r0:r1], o_div[r0:r1], o_settled[r0:r1])
        gen(Ad, Bd, C, bw, Kc, Tc, limit, x0, seg, lv, bd, sg, ybound, T, B, *outs)

    nch = K.shape[0] // lanes
    workers = max(1, min(int(threads), nch))
    if workers == 1:
        for ch in range(nch):
            chunk(ch)
        return
    with ThreadPoolExecutor(max_workers=workers) as pool:
        list(pool.map(chunk, range(nch)))
