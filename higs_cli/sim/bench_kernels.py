"""Yardsticks of ``higs bench``: a plain generic loop and the machine's FMA throughput.

``reference_loop`` is the closed loop written the plain way (matrix-vector loops over x, u, y,
one run, nothing stored, no size specialisation): timed in the same process as the engine's
kernels, it cancels machine speed and load from the figures. ``fma_peak`` measures what one
core sustains on independent fused multiply-adds (the hardware limit the kernels are compared with).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, fastmath={"contract"})
def reference_loop(Ad, Bd, C, bw, ctype, k_h, Tom, limit, x0):
    """Run the closed loop over ``bw.shape[0]`` samples; returns the sum of |y| (keeps it live)."""
    N = bw.shape[0]
    n = Ad.shape[0]
    m = Bd.shape[1]
    p = C.shape[0]
    c = k_h.size
    x = x0.copy()
    xn = np.empty(n)
    u = np.empty(m)
    y = np.zeros(p)
    for i in range(p):
        for j in range(n):
            y[i] += C[i, j] * x[j]
    yn = np.empty(p)
    xh = np.zeros(c)
    acc = 0.0
    for k in range(N):
        for i in range(m):
            src = xh[i] if ctype == 1 else xh[1]
            u[i] = min(max(src, -limit[i]), limit[i])
        for i in range(n):
            s = bw[k, i]
            for j in range(n):
                s += Ad[i, j] * x[j]
            for j in range(m):
                s += Bd[i, j] * u[j]
            xn[i] = s
        for i in range(n):
            x[i] = xn[i]
        for i in range(p):
            s = 0.0
            for j in range(n):
                s += C[i, j] * x[j]
            yn[i] = s
        if ctype == 1:
            for i in range(c):
                b = k_h[i] * yn[i]
                xh[i] = min(max(xh[i] + Tom[i] * y[i], min(0.0, b)), max(0.0, b))
        else:
            b1 = k_h[0] * yn[0]
            v1 = min(max(xh[0] + Tom[0] * y[0], min(0.0, b1)), max(0.0, b1))
            b2 = k_h[1] * v1
            xh[1] = min(max(xh[1] + Tom[1] * xh[0], min(0.0, b2)), max(0.0, b2))
            xh[0] = v1
        for i in range(p):
            y[i] = yn[i]
            acc += abs(yn[i])
    return acc


@njit(cache=True, nogil=True, fastmath={"contract"})
def _fma_loop(a, b, reps):
    acc = np.ones(64)   # 64 independent chains: enough to cover the FMA latency on any core
    for _ in range(reps):
        for j in range(64):
            acc[j] = acc[j] * a + b
    return acc.sum()


def fma_peak(reps: int = 2_000_000, repeats: int = 5) -> float:
    """Median flop/s (2 per FMA) of one thread on independent FMAs."""
    import time

    _fma_loop(0.999999, 1e-9, 10)
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        _fma_loop(0.999999, 1e-9, reps)
        ts.append(time.perf_counter() - t0)
    return 2.0 * 64 * reps / float(np.median(ts))


def flops_per_step(n: int, m: int, p: int, c: int) -> int:
    """Floating-point operations of one closed-loop step (FMA = 2): plant, output, input, controller.

    x+ = Ad x + Bd u + bw: 2 n (n + m) + n; y+ = C x+: 2 p n; per HIGS channel: T omega_h e + xh,
    k_h e (3 flops) and the selects of the projection and saturation (not counted as flops).
    """
    return 2 * n * (n + m) + n + 2 * p * n + 3 * c
