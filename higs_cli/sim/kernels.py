"""numba kernels of the sampled HIGS loop (module level, ``cache=True``).

One step of the loop, sample period ``T``, for sample ``k`` (see :mod:`higs_cli.sim.discrete`):

    u_k     = sat(xh_{k-d}) + w_k                         (d = computation delay, samples)
    x_{k+1} = Ad x_k + Bd u_k                              (exact ZOH plant)
    e_{k+1} = C x_{k+1}
    xh_{k+1} = clip(xh_k + T omega_h e_k, between 0 and k_h e_{k+1})   (integrate, then project)

Cascade (SISO): e1 = y, e2 = x1 (output of H1), u = x2; each stage integrates then projects.
``ctype``: 0 open loop (u = w, y = C x + D u), 1 single/multi HIGS (one per channel), 2 cascade.

Subnormal numbers: a well-damped loop decays to 1e-300 within a second, and subnormal arithmetic
is ~10x slower; every ``FLUSH_EVERY`` samples, state entries below ``tiny`` (1e-290 of the
divergence bound, far below any round-off of the run) are set to 0.

No fast-math at all (``FM = False``): with FMA contraction the plant update gave different last
bits on CPUs with and without FMA hardware, and turning it off costs about 1 % (measured, see the
benchmark notes). The projection is done with plain comparisons against the very product
``k_h * e`` that the invariant check recomputes, so the sector holds exactly at every sample.

The controller update has ONE operation order, shared with the C code of ``higs codegen``
(docs/codegen.md), and is never contracted (:func:`_integrate_project` is compiled with
``fastmath=False`` set explicitly, since numba lets a callee inherit an unset flag from its caller;
then LLVM cannot fuse its multiply and add into an FMA even when inlined):

    cand = xh + Tom * e_prev        (Tom = T * omega_h, rounded once, in Python)
    b    = k_h * e                  (one rounded product)
    lo = b if b < 0.0 else 0.0;  hi = b if b > 0.0 else 0.0     (Python min/max semantics)
    xh   = hi if cand > hi else (lo if cand < lo else cand)
    out  = sat(xh): t = -limit if -limit > xh else xh;  out = limit if limit < t else t

each step rounded to double (IEEE 754, round to nearest). A C compiler gives the same bits with
``-std=c11 -ffp-contract=off`` (GCC's default ``-ffp-contract=fast`` in GNU mode may fuse).
"""

from __future__ import annotations

import numpy as np
from numba import njit

FM = False   # same bits on every CPU (see the module docstring)
FLUSH_EVERY = 32
GAIN = 1
INTEGRATOR = 0


@njit(cache=True, fastmath=FM)
def _proj(cand, b):
    """Clip ``cand`` to the interval between 0 and ``b``; returns (value, mode)."""
    lo = min(0.0, b)
    hi = max(0.0, b)
    if cand > hi:
        return hi, (GAIN if hi != 0.0 else INTEGRATOR)
    if cand < lo:
        return lo, (GAIN if lo != 0.0 else INTEGRATOR)
    return cand, INTEGRATOR


@njit(cache=True, fastmath=False)  # set explicitly: an unset flag is inherited from the caller
def _integrate_project(xh, tom, e_prev, b):
    """Integrate then project, IEEE double without contraction (the order ``higs codegen`` emits)."""
    return _proj(xh + tom * e_prev, b)


@njit(cache=True, fastmath=FM)
def loop_generic(Ad, Bd, C, D, w, ctype, k_h, Tom, delay, limit, x0, ybound,
                 X, Y, U, XH, E, M):
    """Run the loop for ``w.shape[0]`` samples, writing every sample into X, Y, U, XH, E, M.

    ``Tom = T * omega_h``; ``limit`` is the per-channel controller output limit (inf = none).
    Returns (samples written, projections onto k_h e, diverged).
    """
    N = w.shape[0]
    n = Ad.shape[0]
    m = Bd.shape[1]
    p = C.shape[0]
    nh = k_h.size
    x = x0.copy()
    xn = np.empty(n)
    xh = np.zeros(nh)
    e = np.zeros(nh)
    mode = np.zeros(nh, np.int8)
    ring = np.zeros((delay + 1, m))
    u = np.empty(m)
    y = np.empty(p)
    yn = np.empty(p)
    for i in range(p):
        s = 0.0
        for j in range(n):
            s += C[i, j] * x[j]
        if ctype == 0:
            for j in range(m):
                s += D[i, j] * w[0, j]
        y[i] = s
    if ctype == 1:
        for i in range(nh):
            e[i] = y[i]
    elif ctype == 2:
        e[0] = y[0]
        e[1] = 0.0
    events = 0
    tiny = 1e-290 * ybound if ybound < 1e200 else 0.0
    for k in range(N):
        if k % FLUSH_EVERY == 0:
            for i in range(n):
                if abs(x[i]) < tiny:
                    x[i] = 0.0
            for i in range(nh):
                if abs(xh[i]) < tiny:
                    xh[i] = 0.0
        slot = k % (delay + 1)
        if ctype == 1:
            for i in range(m):
                ring[slot, i] = min(max(xh[i], -limit[i]), limit[i])
        elif ctype == 2:
            ring[slot, 0] = min(max(xh[1], -limit[0]), limit[0])
        rd = (k + 1) % (delay + 1)
        for i in range(m):
            u[i] = w[k, i] + (ring[rd, i] if ctype != 0 else 0.0)
        for j in range(n):
            X[k, j] = x[j]
        for i in range(p):
            Y[k, i] = y[i]
        for i in range(m):
            U[k, i] = u[i]
        for i in range(nh):
            XH[k, i] = xh[i]
            E[k, i] = e[i]
            M[k, i] = mode[i]
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += Ad[i, j] * x[j]
            for j in range(m):
                s += Bd[i, j] * u[j]
            xn[i] = s
        for i in range(n):
            x[i] = xn[i]
        bad = False
        for i in range(p):
            s = 0.0
            for j in range(n):
                s += C[i, j] * x[j]
            if ctype == 0 and k + 1 < N:
                for j in range(m):
                    s += D[i, j] * w[k + 1, j]
            yn[i] = s
            if not abs(s) <= ybound:  # also catches NaN
                bad = True
        if bad:
            return k + 1, events, True
        if ctype == 1:
            for i in range(nh):
                v, md = _integrate_project(xh[i], Tom[i], e[i], k_h[i] * yn[i])
                xh[i] = v
                mode[i] = md
                events += md
                e[i] = yn[i]
        elif ctype == 2:
            v1, m1 = _integrate_project(xh[0], Tom[0], e[0], k_h[0] * yn[0])
            v2, m2 = _integrate_project(xh[1], Tom[1], xh[0], k_h[1] * v1)
            xh[0] = v1
            xh[1] = v2
            mode[0] = m1
            mode[1] = m2
            events += m1 + m2
            e[0] = yn[0]
            e[1] = v1
        for i in range(p):
            y[i] = yn[i]
    return N, events, False


@njit(cache=True, fastmath=FM)
def loop_n4m2(Ad, Bd, C, w, k_h, Tom, limit, x0, ybound, X, Y, U, XH, M):
    """Size-specialized multi-HIGS loop: 4 states, 2 inputs, 2 outputs, no delay.

    The loop of :func:`loop_generic` (ctype 1, delay 0) unrolled into scalars, with pairwise sums.
    ``E`` equals ``Y`` for a multi-HIGS and is not written. The engine now runs the kernels of
    :mod:`higs_cli.sim.codegen_single`, which repeat these operations (this one, and
    :func:`loop_generic` for other shapes, are what the tests compare them with, bit for bit).
    """
    N = w.shape[0]
    a00, a01, a02, a03 = Ad[0, 0], Ad[0, 1], Ad[0, 2], Ad[0, 3]
    a10, a11, a12, a13 = Ad[1, 0], Ad[1, 1], Ad[1, 2], Ad[1, 3]
    a20, a21, a22, a23 = Ad[2, 0], Ad[2, 1], Ad[2, 2], Ad[2, 3]
    a30, a31, a32, a33 = Ad[3, 0], Ad[3, 1], Ad[3, 2], Ad[3, 3]
    b00, b01, b10, b11 = Bd[0, 0], Bd[0, 1], Bd[1, 0], Bd[1, 1]
    b20, b21, b30, b31 = Bd[2, 0], Bd[2, 1], Bd[3, 0], Bd[3, 1]
    c00, c01, c02, c03 = C[0, 0], C[0, 1], C[0, 2], C[0, 3]
    c10, c11, c12, c13 = C[1, 0], C[1, 1], C[1, 2], C[1, 3]
    k0, k1 = k_h[0], k_h[1]
    t0, t1 = Tom[0], Tom[1]
    l0, l1 = limit[0], limit[1]
    x_0, x_1, x_2, x_3 = x0[0], x0[1], x0[2], x0[3]
    y0 = c00 * x_0 + c01 * x_1 + c02 * x_2 + c03 * x_3
    y1 = c10 * x_0 + c11 * x_1 + c12 * x_2 + c13 * x_3
    h0 = 0.0
    h1 = 0.0
    m0 = 0
    m1 = 0
    events = 0
    tiny = 1e-290 * ybound if ybound < 1e200 else 0.0
    for k in range(N):
        if k % FLUSH_EVERY == 0:
            x_0 = 0.0 if abs(x_0) < tiny else x_0
            x_1 = 0.0 if abs(x_1) < tiny else x_1
            x_2 = 0.0 if abs(x_2) < tiny else x_2
            x_3 = 0.0 if abs(x_3) < tiny else x_3
            h0 = 0.0 if abs(h0) < tiny else h0
            h1 = 0.0 if abs(h1) < tiny else h1
        u0 = w[k, 0] + min(max(h0, -l0), l0)
        u1 = w[k, 1] + min(max(h1, -l1), l1)
        X[k, 0] = x_0
        X[k, 1] = x_1
        X[k, 2] = x_2
        X[k, 3] = x_3
        Y[k, 0] = y0
        Y[k, 1] = y1
        U[k, 0] = u0
        U[k, 1] = u1
        XH[k, 0] = h0
        XH[k, 1] = h1
        M[k, 0] = m0
        M[k, 1] = m1
        n0 = (a00 * x_0 + a01 * x_1) + (a02 * x_2 + a03 * x_3) + (b00 * u0 + b01 * u1)
        n1 = (a10 * x_0 + a11 * x_1) + (a12 * x_2 + a13 * x_3) + (b10 * u0 + b11 * u1)
        n2 = (a20 * x_0 + a21 * x_1) + (a22 * x_2 + a23 * x_3) + (b20 * u0 + b21 * u1)
        n3 = (a30 * x_0 + a31 * x_1) + (a32 * x_2 + a33 * x_3) + (b30 * u0 + b31 * u1)
        x_0, x_1, x_2, x_3 = n0, n1, n2, n3
        z0 = (c00 * x_0 + c01 * x_1) + (c02 * x_2 + c03 * x_3)
        z1 = (c10 * x_0 + c11 * x_1) + (c12 * x_2 + c13 * x_3)
        if not (abs(z0) <= ybound and abs(z1) <= ybound):
            return k + 1, events, True
        h0, m0 = _integrate_project(h0, t0, y0, k0 * z0)
        h1, m1 = _integrate_project(h1, t1, y1, k1 * z1)
        events += m0 + m1
        y0 = z0
        y1 = z1
    return N, events, False
