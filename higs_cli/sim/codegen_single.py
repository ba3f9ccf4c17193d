"""The single-run accelerator: kernels generated per loop shape and per set of stored arrays.

An optional back end behind the interface of :func:`higs_cli.sim.discrete.loop_runner`, chosen by
its one rule (:func:`higs_cli.sim.sampled.accelerated`). A kernel is specialised to (states n,
inputs m, outputs p, controller type, delay, saturation, stored arrays): the matrix-vector
products are unrolled into scalar expressions, the delay line is a chain of scalars, an array the
caller did not ask for is never written, and when every output limit is infinite the saturation is
left out (``saturate(h, inf)`` is ``h`` exactly). Each variant is its own jitted function.

The arithmetic is that of the generic kernel :func:`higs_cli.sim.kernels.loop_generic`, operation
by operation (the same sums, the step :func:`~higs_cli.sim.kernels.integrate_project` and
:func:`~higs_cli.sim.kernels.saturate` imported, not rewritten), so every stored array is
bit-identical to it. Tiny states are flushed every ``FLUSH_EVERY`` samples (here at the start of
each block of that many samples, so the sample loop has no modulo test); the sample index is
unsigned, so numba adds no negative-index fix-up to the array accesses.

The sources go to the folder of :func:`cache_dir`, named by the variant and a hash of the source,
so numba's ``cache=True`` keeps the machine code between processes.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from pathlib import Path

VERSION = "3"
STORES = ("x", "y", "u", "h", "e")   # h: x_h and mode together; e: the HIGS inputs


def cache_dir() -> Path:
    """Folder of the generated sources (``HIGS_KERNEL_CACHE`` or the user cache folder)."""
    env = os.environ.get("HIGS_KERNEL_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "higs" / "kernels"


def chain(start: str, terms: list[str]) -> str:
    """The generic kernel's sum as an expression, ``start + t0 + t1 + ...`` left to right (as
    ``s = start; s += t`` does; the kernels start at ``0.0``)."""
    return " + ".join([start, *terms])


def _project(emit, h: str, md: str, t_om: str, e_prev: str, b: str) -> None:
    """The step of :func:`higs_cli.sim.kernels.integrate_project` (imported by the source)."""
    emit(f"{h}, {md} = integrate_project({h}, {t_om}, {e_prev}, {b})")


def _prologue(L1, n, m, p, c, ctype, delay) -> None:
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
        L1(f"t{i} = t_omega_h[{i}]")
        L1(f"h{i} = 0.0")
        L1(f"md{i} = False")
    for i in range(m):
        L1(f"l{i} = limit[{i}]")
        for s in range(1, delay + 1):
            L1(f"r{s}_{i} = 0.0")
    for j in range(n):
        L1(f"xs{j} = x0[{j}]")
    for i in range(p):
        d = [f"d{i}_{j} * w[0, {j}]" for j in range(m)] if ctype == 0 else []
        L1(f"y{i} = {chain('0.0', [f'c{i}_{j} * xs{j}' for j in range(n)] + d)}")
    if ctype == 2:
        L1("e1 = 0.0")   # the cascade's second input: H1's output before any flush
    L1("events = 0")
    L1("tiny = 1e-290 * ybound if ybound < 1e200 else 0.0")


def _sample(L3, L4, n, m, p, c, ctype, delay, sat, stores) -> None:
    """One sample: input, stores, plant update, divergence test, HIGS update."""
    src = [f"h{i}" for i in range(m)] if ctype == 1 else ["h1"]
    for i in range(m):
        if ctype == 0:
            L3(f"u{i} = w[k, {i}] + 0.0")
            continue
        s = f"saturate({src[i]}, l{i})" if sat else src[i]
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
    if "e" in stores:
        for i, v in enumerate(["y0", "e1"] if ctype == 2 else [f"y{i}" for i in range(c)]):
            L3(f"E[k, {i}] = {v}")
    for i in range(n):
        L3(f"n{i} = {chain('0.0', [f'a{i}_{j} * xs{j}' for j in range(n)] + [f'b{i}_{j} * u{j}' for j in range(m)])}")
    L3(", ".join(f"xs{j}" for j in range(n)) + " = " + ", ".join(f"n{j}" for j in range(n)))
    for i in range(p):
        L3(f"z{i} = {chain('0.0', [f'c{i}_{j} * xs{j}' for j in range(n)])}")
        if ctype == 0:
            L3("if k + ONE < NU:")
            L4(f"z{i} = {chain(f'z{i}', [f'd{i}_{j} * w[k + ONE, {j}]' for j in range(m)])}")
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


def source(n: int, m: int, p: int, ctype: int, delay: int, sat: bool, stores: tuple[str, ...]) -> str:
    """Python source of the kernel ``run`` (the arguments of ``loop_generic``; ``ctype`` and
    ``delay`` are fixed in the source, the values passed are ignored)."""
    c = {0: 0, 1: m, 2: 2}[ctype]
    lines: list[str] = []

    def emitter(depth):
        return lambda s: lines.append("    " * depth + s)

    L0, L1, L3, L4 = emitter(0), emitter(1), emitter(3), emitter(4)
    L0("import numpy as np")
    L0("from numba import njit")
    L0("")
    L0("from higs_cli.sim.kernels import FLUSH_EVERY, integrate_project, saturate")
    L0("")
    L0("")
    L0("@njit(cache=True, nogil=True, fastmath=False)  # no contraction: same bits on every CPU")
    L0("def run(Ad, Bd, C, D, w, ctype_, k_h, t_omega_h, delay_, limit, x0, ybound, X, Y, U, XH, E, M):")
    L1("N = w.shape[0]")
    L1("NU = np.uint64(N)   # unsigned sample index: no negative-index fix-up on every access")
    L1("ONE = np.uint64(1)")
    L1("BLK = np.uint64(FLUSH_EVERY)")
    _prologue(L1, n, m, p, c, ctype, delay)
    L1("for kb in range(np.uint64(0), NU, BLK):  # flush decayed states out of slow subnormal arithmetic")
    for v in [f"xs{j}" for j in range(n)] + [f"h{i}" for i in range(c)]:
        lines.append(f"        {v} = 0.0 if abs({v}) < tiny else {v}")
    lines.append("        for k in range(kb, min(kb + BLK, NU)):")
    _sample(L3, L4, n, m, p, c, ctype, delay, sat, stores)
    L1("return N, events, False")
    return "\n".join(lines) + "\n"


_LOADED: dict[tuple, object] = {}


def _write(folder: Path, name: str, src: str) -> Path:
    path = folder / f"{name}.py"
    if not path.exists() or path.read_text() != src:
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f".{name}.{os.getpid()}.tmp"
        tmp.write_text(src)
        os.replace(tmp, path)   # atomic: a parallel process never imports half a file
    return path


def load(name: str, src: str, func: str):
    """Write ``src`` to the cache folder as module ``name`` (once) and return its function ``func``."""
    try:
        path = _write(cache_dir(), name, src)
    except OSError:             # read-only cache folder: a private temporary one (no reuse across processes)
        import tempfile

        path = _write(Path(tempfile.mkdtemp(prefix="higs-kernels-")), name, src)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod     # numba's cache locates the function through its module
    spec.loader.exec_module(mod)
    return getattr(mod, func)


def _step_source() -> bytes:
    """The text of the modules whose functions the generated source inlines (the step, the
    saturation, the projection): part of the file name, so numba's cache of a generated kernel,
    which only watches its own file, never serves a step that has changed since."""
    from higs_cli.sim import kernels, sampled

    return b"".join(Path(m.__file__).read_bytes() for m in (kernels, sampled))


def single_kernel(n: int, m: int, p: int, ctype: int, delay: int, sat: bool, stores: tuple[str, ...]):
    """The generated kernel of this variant (written and imported on first use).

    ``stores``: the arrays it writes, a subset of :data:`STORES` (``h``: x_h and mode).
    """
    stores = tuple(s for s in STORES if s in stores)
    key = (n, m, p, ctype, delay, bool(sat), stores)
    fn = _LOADED.get(key)
    if fn is None:
        src = source(*key)
        tag = hashlib.sha1(src.encode() + _step_source()).hexdigest()[:10]
        name = (f"higs_single_n{n}m{m}p{p}c{ctype}d{delay}{'s' if sat else 'n'}"
                f"_{''.join(stores) or 'none'}_v{VERSION}_{tag}")
        fn = _LOADED[key] = load(name, src, "run")
    return fn
