"""Yardsticks of ``higs bench``: the published plain-loop reference and the machine's FMA throughput.

:func:`reference_loop` is the loop of ``../shared/bench/refsim.py``, the yardstick the engine's
speed is quoted against: one run, dense generic-size matrix-vector loops, ``y`` stored every
sample, the disturbance added to the HIGS output inside the ``Bd`` product, and its HIGS update
(integrate with ``e_k``, project onto ``k_h e_k``; a yardstick, not the engine's step, which
projects onto ``k_h e_{k+1}``: see :mod:`higs_cli.sim.kernels`). Timed in the same process as the
engine's kernels, on the same plant and run, it cancels machine speed and load from the ratios.
:func:`fma_peak` measures what one core sustains on independent fused multiply-adds.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def reference_loop(Ad, Bd, C, k_h, t_omega_h, d, x, xh, Y):
    """``d.shape[0]`` samples of the yardstick loop from state ``x``, HIGS state ``xh`` (both
    updated in place); ``Y`` receives y at every sample."""
    n, m, p = Ad.shape[0], Bd.shape[1], C.shape[0]
    xn = np.empty(n)
    e = np.empty(p)
    for k in range(d.shape[0]):
        for i in range(p):
            s = 0.0
            for j in range(n):
                s += C[i, j] * x[j]
            Y[k, i] = s
            e[i] = s
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += Ad[i, j] * x[j]
            for j in range(m):
                s += Bd[i, j] * (xh[j] + d[k, j])
            xn[i] = s
        x[:] = xn
        for i in range(m):
            v = xh[i] + t_omega_h[i] * e[i]
            b = k_h[i] * e[i]
            xh[i] = min(max(v, min(b, 0.0)), max(b, 0.0))


def reference_args(Ad, Bd, C, k_h, t_omega_h, samples: int, sample_rate_hz: float):
    """A closure running the yardstick's run: ``samples`` samples of a 0.1 square wave at 10 Hz on
    every input (the run of refsim.py), from rest."""
    n, m = Bd.shape
    t = np.arange(samples) / sample_rate_hz
    d = np.repeat((0.1 * ((t * 10) % 1 < 0.5))[:, None], m, 1)
    Y = np.empty((samples, C.shape[0]))
    k = np.ascontiguousarray(k_h, float)
    t_om = np.ascontiguousarray(t_omega_h, float)

    def run():
        reference_loop(Ad, Bd, C, k, t_om, d, np.zeros(n), np.zeros(m), Y)

    return run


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
    """Floating-point operations of one closed-loop step (multiply-add = 2): plant, output, input, controller.

    x+ = Ad x + Bd u + (disturbance): 2 n (n + m) + n; y+ = C x+: 2 p n; per HIGS channel:
    T omega_h e + xh, k_h e (3 flops); the selects of the projection and saturation not counted.
    """
    return 2 * n * (n + m) + n + 2 * p * n + 3 * c
