"""The compiled inner loop of the two-channel family bound (:func:`higs_cli.family.bound._bloch_lower`).

For every (frequency interval, r-box) pair it sums, over the modes, the smallest lower bound over the
mode's parameter sub-boxes of ``v* He M_k v`` in the Bloch form (docs/families.md). The arithmetic is
the outward-rounded interval arithmetic of :mod:`higs_cli.family.interval`, operation for operation
(``down``/``up`` are the same expressions): only correctly rounded ``+ - *`` and comparisons, compiled
without fast-math, so the bounds do not depend on the CPU. One explicit signature, compiled once per
install (``cache=True``).
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

_REL = 2.0 ** -51
_TINY = 2.0 ** -1000
# No NaN and no infinity ever reaches the kernel (its contract), so LLVM may assume none: that lets it
# vectorize the min reductions. No reassociation or contraction is allowed: every + - * stays one
# correctly rounded IEEE operation, as the outward rounding requires.
_FLAGS = {"nnan", "ninf", "nsz"}
_opts = dict(cache=True, nogil=True, fastmath=_FLAGS, error_model="numpy")

_f8v = types.float64[:]
_f8m = types.float64[:, :]
_i8v = types.int64[:]
BLOCH_SIG = types.void(_f8m, _f8m, _f8m, _f8m, _f8m, _f8m, _i8v, _f8v, _i8v, types.float64[:, :, :],
                       _f8v, types.int64[:, :])


@njit(inline="always", fastmath=_FLAGS)
def _down(x):
    return x - (abs(x) * _REL + _TINY)


@njit(inline="always", fastmath=_FLAGS)
def _up(x):
    return x + (abs(x) * _REL + _TINY)


@njit(inline="always", fastmath=_FLAGS)
def _min(a, b):  # inputs are finite (bloch_eval's contract): no NaN to propagate
    return a if a < b else b


@njit(inline="always", fastmath=_FLAGS)
def _max(a, b):
    return a if a > b else b


@njit(inline="always", fastmath=_FLAGS)
def _term(h0, k0, r0, r1, i0, i1, p0, p1, m0, m1, y0, y1, z0, z1):
    """Lower bound of one sub-box's v* He M_k v over the r-box (its Bloch form, lower ends only:
    1 +- X >= 0 on the ball, so those products take two candidates)."""
    a = _down(_min(p0 * h0, p1 * h0))
    b = _down(_min(m0 * k0, m1 * k0))
    c = _down(_min(_min(y0 * r0, y0 * r1), _min(y1 * r0, y1 * r1)))
    q = _down(_down(0.5 * _down(a + b)) + c)
    return _down(q - _up(_max(_max(z0 * i0, z0 * i1), _max(z1 * i0, z1 * i1))))


@njit([BLOCH_SIG], **_opts)
def bloch_eval(h0, k0, r0, r1, i0, i1, offsets, tau, wi, boxes, total, args):
    """Fill ``total[n]`` (lower bound of v* He Z v over r-box ``n`` at frequency interval ``wi[n]``) and,
    where ``args[0, n] >= 0`` on entry, ``args[k, n]`` (the sub-box of mode ``k`` attaining its minimum,
    first index on ties); the caller asks for the arguments of the few boxes it needs them for.

    ``h0 .. i1[w, j]``: the lower ends of h11 and h22, and the intervals of Re h12 and Im h12, of the
    sub-boxes of every mode side by side (mode ``k`` owns columns ``offsets[k]:offsets[k + 1]``), all
    finite with magnitude below 1e300 (the caller fails the other frequency intervals), so no product
    or sum overflows and no NaN arises."""
    nmodes = offsets.size - 1
    for n in range(wi.size):
        w = wi[n]
        x0, x1 = boxes[n, 0, 0], boxes[n, 0, 1]
        y0, y1 = boxes[n, 1, 0], boxes[n, 1, 1]
        z0, z1 = boxes[n, 2, 0], boxes[n, 2, 1]
        p0, p1 = _down(1.0 + x0), _up(1.0 + x1)  # 1 + X, nonnegative
        m0, m1 = _down(1.0 - x1), _up(1.0 - x0)  # 1 - X, nonnegative
        tot = _down(0.5 * _down(_min(p0 * tau[0], p1 * tau[0]) + _min(m0 * tau[1], m1 * tau[1])))
        want = args[0, n] >= 0
        for k in range(nmodes):
            j0 = offsets[k]
            best = _term(h0[w, j0], k0[w, j0], r0[w, j0], r1[w, j0], i0[w, j0], i1[w, j0],
                         p0, p1, m0, m1, y0, y1, z0, z1)
            for j in range(j0 + 1, offsets[k + 1]):
                best = _min(best, _term(h0[w, j], k0[w, j], r0[w, j], r1[w, j], i0[w, j], i1[w, j],
                                        p0, p1, m0, m1, y0, y1, z0, z1))
            if want:
                for j in range(j0, offsets[k + 1]):
                    if _term(h0[w, j], k0[w, j], r0[w, j], r1[w, j], i0[w, j], i1[w, j],
                             p0, p1, m0, m1, y0, y1, z0, z1) == best:
                        args[k, n] = j - j0
                        break
            tot = _down(tot + best)
        total[n] = tot
