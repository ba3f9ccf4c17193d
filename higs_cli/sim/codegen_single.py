"""Single-run kernels generated per loop shape and per set of stored arrays, cached on disk.

A kernel is specialised to (states n, inputs m, outputs p, controller type, delay, summation
order, saturation, stored arrays): the matrix-vector products are unrolled into scalar
expressions, the delay line is a chain of scalars, an array the caller did not ask for is never
written, and when every output limit is infinite the saturation is left out (``min(max(h, -inf),
inf)`` is ``h`` exactly). Each variant is its own jitted function, so none of these choices is a
run-time branch in the sample loop.

The arithmetic is that of :mod:`higs_cli.sim.kernels`, operation by operation, so every stored array
is bit-identical to the hand-written kernels:

- ``pairwise`` (the 4-state, 2-channel multi-HIGS without delay): the sums of
  :func:`~higs_cli.sim.kernels.loop_n4m2` (pairs of products, pairs added left to right; the first
  output a plain left-to-right sum);
- otherwise the sequential sums from ``0.0`` of :func:`~higs_cli.sim.kernels.loop_generic` (the
  order of the C harness of ``higs codegen``), the feedthrough ``D w`` added in the open loop;
- the projection of :func:`~higs_cli.sim.kernels._proj`, written inline, never contracted
  (``fastmath=False``), tiny states flushed every ``FLUSH_EVERY`` samples (here at the start of
  each block of that many samples, so the sample loop has no modulo test); the sample index is
  unsigned, so numba adds no negative-index fix-up to the array accesses.

The sources go to the folder of :func:`higs_cli.sim.codegen_kernels.cache_dir`, named by the variant
and a hash of the source, so numba's ``cache=True`` keeps the machine code between processes.
"""

from __future__ import annotations

import hashlib
import importlib.util
import sys
from pathlib import Path

VERSION = "2"
MAX_STATES = 16   # larger plants run kernels.loop_generic (the unrolled source grows as n^2)
STORES = ("x", "y", "u", "h", "e")   # h: x_h and mode together; e: the cascade's HIGS inputs
FLUSH_EVERY = 32                # as higs_cli.sim.kernels.FLUSH_EVERY (a test checks they agree)


def _seq(terms: list[str]) -> str:
    """``0.0 + t0 + t1 + ...`` evaluated left to right, as ``s = 0.0; s += t`` does."""
    return " + ".join(["0.0", *terms])


def _pairs(terms: list[str]) -> str:
    """``(t0 + t1) + (t2 + t3) + ...``: the pairwise sums of ``loop_n4m2``."""
    return " + ".join(f"({terms[i]} + {terms[i + 1]})" if i + 1 < len(terms) else terms[i]
                      for i in range(0, len(terms), 2))


def _project(emit, h: str, md: str, tom: str, e_prev: str, b: str) -> None:
    """Inline ``_integrate_project``: integrate, clip to [min(0, b), max(0, b)], mode."""
    emit(f"cand = {h} + {tom} * {e_prev}")
    emit(f"bb = {b}")
    emit("lo = min(0.0, bb)")
    emit("hi = max(0.0, bb)")
    emit("if cand > hi:")
    emit(f"    {h} = hi")
    emit(f"    {md} = 1 if hi != 0.0 else 0")
    emit("elif cand < lo:")
    emit(f"    {h} = lo")
    emit(f"    {md} = 1 if lo != 0.0 else 0")
    emit("else:")
    emit(f"    {h} = cand")
    emit(f"    {md} = 0")


def _prologue(L1, n, m, p, c, ctype, delay, pairwise) -> None:
    """Coefficients as scalars, the initial state and output, the delay line."""
    for i in range(n):
        L1(", ".join(f"a{i}_{j}" for j in range(n)) + " = " + ", ".join(f"Ad[{i}, {j}]" for j in range(n)))
        L1(", ".join(f"b{i}_{j}" for j in range(m)) + " = " + ", ".join(f"Bd[{i}, {j}]" for j in range(m)))
    for i in range(p):
        L1(", ".join(f"c{i}_{j}" for j in range(n)) + " = " + ", ".join(f"C[{i}, {j}]" for j in range(n)))
        if ctype == 0:
            L1(", ".join(f"d{i}_{j}" for j in range(m)) + " = " + ", ".join(f"D[{i}, {j}]" for j in range(m)))
    for i in range(c):
        L1(f"k{i} = k_h[{i}]")
        L1(f"t{i} = Tom[{i}]")
        L1(f"h{i} = 0.0")
        L1(f"md{i} = 0")
    for i in range(m):
        L1(f"l{i} = limit[{i}]")
        for s in range(1, delay + 1):
            L1(f"r{s}_{i} = 0.0")
    for j in range(n):
        L1(f"xs{j} = x0[{j}]")
    for i in range(p):
        cx = [f"c{i}_{j} * xs{j}" for j in range(n)]
        if pairwise:
            L1(f"y{i} = {' + '.join(cx)}")
        else:
            L1(f"y{i} = {_seq(cx + ([f'd{i}_{j} * w[0, {j}]' for j in range(m)] if ctype == 0 else []))}")
    if ctype == 2:
        L1("e1 = 0.0")   # the cascade's second input: H1's output before any flush
    L1("events = 0")
    L1("tiny = 1e-290 * ybound if ybound < 1e200 else 0.0")


def _sample(L3, L4, n, m, p, c, ctype, delay, pairwise, sat, stores) -> None:
    """One sample: input, stores, plant update, divergence test, HIGS update."""
    src = [f"h{i}" for i in range(m)] if ctype == 1 else ["h1"]
    for i in range(m):
        if ctype == 0:
            L3(f"u{i} = w[k, {i}] + 0.0")
            continue
        s = f"min(max({src[i]}, -l{i}), l{i})" if sat else src[i]
        if delay == 0:
            L3(f"u{i} = w[k, {i}] + {s}")
        else:   # r{d}_i holds the controller output of d samples ago (0.0 before the first one)
            L3(f"u{i} = w[k, {i}] + r{delay}_{i}")
            for d in range(delay, 1, -1):
                L3(f"r{d}_{i} = r{d - 1}_{i}")
            L3(f"r1_{i} = {s}")
    if "x" in stores:
        for j in range(n):
            L3(f"X[k, {j}] = xs{j}")
    if "y" in stores:
        for i in range(p):
            L3(f"Y[k, {i}] = y{i}")
    if "u" in stores:
        for i in range(m):
            L3(f"U[k, {i}] = u{i}")
    if "h" in stores:
        for i in range(c):
            L3(f"XH[k, {i}] = h{i}")
            L3(f"M[k, {i}] = md{i}")
    if "e" in stores and ctype == 2:
        L3("E[k, 0] = y0")
        L3("E[k, 1] = e1")
    for i in range(n):
        ax = [f"a{i}_{j} * xs{j}" for j in range(n)]
        bu = [f"b{i}_{j} * u{j}" for j in range(m)]
        L3(f"n{i} = {_pairs(ax) + ' + ' + _pairs(bu) if pairwise else _seq(ax + bu)}")
    L3(", ".join(f"xs{j}" for j in range(n)) + " = " + ", ".join(f"n{j}" for j in range(n)))
    for i in range(p):
        cx = [f"c{i}_{j} * xs{j}" for j in range(n)]
        if ctype == 0:
            L3(f"z{i} = {_seq(cx)}")
            L3("if k + ONE < NU:")
            L4(f"z{i} = {' + '.join([f'z{i}'] + [f'd{i}_{j} * w[k + ONE, {j}]' for j in range(m)])}")
        else:
            L3(f"z{i} = {_pairs(cx) if pairwise else _seq(cx)}")
    L3(f"if not ({' and '.join(f'abs(z{i}) <= ybound' for i in range(p))}):")
    L4("return np.int64(k) + 1, events, True")
    if ctype == 1:
        for i in range(c):
            _project(L3, f"h{i}", f"md{i}", f"t{i}", f"y{i}", f"k{i} * z{i}")
            L3(f"events += md{i}")
    elif ctype == 2:
        L3("hp0 = h0")
        _project(L3, "h0", "md0", "t0", "y0", "k0 * z0")
        _project(L3, "h1", "md1", "t1", "hp0", "k1 * h0")
        L3("e1 = h0")
        L3("events += md0 + md1")
    for i in range(p):
        L3(f"y{i} = z{i}")


def source(n: int, m: int, p: int, ctype: int, delay: int, pairwise: bool, sat: bool,
           stores: tuple[str, ...]) -> str:
    """Python source of the kernel ``run`` (the arguments of ``loop_generic`` but ``ctype`` and ``delay``).

    ``E`` is written only for a cascade (``e`` in ``stores``); for a multi-HIGS it equals ``Y``.
    """
    c = {0: 0, 1: m, 2: 2}[ctype]
    lines: list[str] = []

    def emitter(depth):
        return lambda s: lines.append("    " * depth + s)

    L0, L1, L3, L4 = emitter(0), emitter(1), emitter(3), emitter(4)
    L0("import numpy as np")
    L0("from numba import njit")
    L0("")
    L0(f"FLUSH_EVERY = {FLUSH_EVERY}")
    L0("")
    L0("")
    L0("@njit(cache=True, nogil=True, fastmath=False)  # no contraction: same bits on every CPU")
    L0("def run(Ad, Bd, C, D, w, k_h, Tom, limit, x0, ybound, X, Y, U, XH, E, M):")
    L1("N = w.shape[0]")
    L1("NU = np.uint64(N)   # unsigned sample index: no negative-index fix-up on every access")
    L1("ONE = np.uint64(1)")
    L1("BLK = np.uint64(FLUSH_EVERY)")
    _prologue(L1, n, m, p, c, ctype, delay, pairwise)
    L1("for kb in range(np.uint64(0), NU, BLK):  # flush decayed states out of slow subnormal arithmetic")
    for v in [f"xs{j}" for j in range(n)] + [f"h{i}" for i in range(c)]:
        lines.append(f"        {v} = 0.0 if abs({v}) < tiny else {v}")
    lines.append("        for k in range(kb, min(kb + BLK, NU)):")
    _sample(L3, L4, n, m, p, c, ctype, delay, pairwise, sat, stores)
    L1("return N, events, False")
    return "\n".join(lines) + "\n"


_LOADED: dict[tuple, object] = {}


def single_kernel(n: int, m: int, p: int, ctype: int, delay: int, pairwise: bool, sat: bool,
                  stores: tuple[str, ...]):
    """The generated kernel of this variant (written and imported on first use).

    ``stores``: the arrays it writes, a subset of :data:`STORES` (``h``: x_h and mode).
    """
    stores = tuple(s for s in STORES if s in stores)
    key = (n, m, p, ctype, delay, bool(pairwise), bool(sat), stores)
    fn = _LOADED.get(key)
    if fn is not None:
        return fn
    from higs_cli.sim.codegen_kernels import _write, cache_dir

    src = source(*key)
    tag = hashlib.sha1(src.encode()).hexdigest()[:10]
    name = (f"higs_single_n{n}m{m}p{p}c{ctype}d{delay}{'P' if pairwise else 'S'}{'s' if sat else 'n'}"
            f"_{''.join(stores) or 'none'}_v{VERSION}_{tag}")
    try:
        path = _write(cache_dir(), name, src)
    except OSError:             # read-only cache folder: a private temporary one (no reuse across processes)
        import tempfile

        path = _write(Path(tempfile.mkdtemp(prefix="higs-kernels-")), name, src)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod     # numba's cache locates the function through its module
    spec.loader.exec_module(mod)
    _LOADED[key] = mod.run
    return mod.run
