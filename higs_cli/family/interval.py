"""Vectorized interval arithmetic with outward rounding (the rigorous part of the family bound).

An interval is a pair ``(lo, hi)`` of float arrays (any broadcastable shapes). Every operation rounds
its result outward by at least one ulp (``x -+ (|x| 2^-51 + 2^-1000)``): an IEEE-754 operation in
round-to-nearest is off by at most half an ulp, so the returned interval contains the exact result for
every real number in the operands. No BLAS and no library function other than the correctly rounded ``+ - * / sqrt`` is used, so
the enclosure does not depend on the CPU.
"""

from __future__ import annotations

import numpy as np

_INF = np.inf


_REL = 2.0 ** -51  # two ulps relative: x - |x| 2^-51 rounds to a number at least one ulp below x
_TINY = 2.0 ** -1000  # and zero moves too


def down(x):
    return x - (np.abs(x) * _REL + _TINY)


def up(x):
    return x + (np.abs(x) * _REL + _TINY)


def point(x):
    x = np.asarray(x, float)
    return x, x


def add(x, y):
    return down(x[0] + y[0]), up(x[1] + y[1])


def sub(x, y):
    return down(x[0] - y[1]), up(x[1] - y[0])


def neg(x):
    return -x[1], -x[0]


def mul(x, y):
    p = (x[0] * y[0], x[0] * y[1], x[1] * y[0], x[1] * y[1])
    lo = np.minimum(np.minimum(p[0], p[1]), np.minimum(p[2], p[3]))
    hi = np.maximum(np.maximum(p[0], p[1]), np.maximum(p[2], p[3]))
    return down(lo), up(hi)


def scale(x, c):
    """x times the float (array) c."""
    c = np.asarray(c, float)
    a, b = x[0] * c, x[1] * c
    return down(np.minimum(a, b)), up(np.maximum(a, b))


def sqr(x):
    a, b = x[0] * x[0], x[1] * x[1]
    hi = np.maximum(a, b)
    lo = np.where((x[0] <= 0) & (x[1] >= 0), 0.0, np.minimum(a, b))
    return np.maximum(down(lo), 0.0), up(hi)


def sqrt(x):
    return np.maximum(down(np.sqrt(np.maximum(down(x[0]), 0.0))), 0.0), up(np.sqrt(np.maximum(x[1], 0.0)))


def recip_pos(x):
    """1 / x for x > 0 (an interval whose lower end is not positive gives [-inf, inf])."""
    ok = x[0] > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        lo = np.where(ok, down(1.0 / np.where(ok, x[1], 1.0)), -_INF)
        hi = np.where(ok, up(1.0 / np.where(ok, x[0], 1.0)), _INF)
    return lo, hi


def hull(x, axis):
    """The smallest interval containing the union along ``axis``."""
    return np.min(x[0], axis=axis), np.max(x[1], axis=axis)
