"""Sweep chunk kernels generated per loop shape and cached on disk.

A kernel is specialised to (states n, inputs m, outputs p, controller type, delay, contraction):
the matrix-vector products are unrolled into scalar expressions over one 1-D array per state
(structure of arrays, lane index innermost), so LLVM vectorizes across runs. Each segment is cut
into blocks of ``B`` samples: a dynamics pass writes the block's outputs into a small buffer, a
second pass computes the metrics from it (compare-selects in the dynamics loop stop the
vectorizer). The source is written to a cache folder named by the shape and imported from there,
so numba's ``cache=True`` keeps the machine code between processes.

The update equations are those of :func:`higs_cli.sim.kernels_batch._chunk` (same flush of tiny
states every 32 samples, same projection), so results agree with it and with single runs to
round-off; with ``contract=False`` nothing is fused (the same bits on every CPU). Plants of more
than ``MAX_STATES`` states get the register-blocked kernels of :mod:`higs_cli.sim.codegen_blocked`
(same signature, same metrics pass, loops over the state index instead of unrolled sums).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from pathlib import Path

VERSION = "1"
# Larger plants use the register-blocked kernels of codegen_blocked: the unrolled source grows as
# n^2 and the compile time faster (44 states: 113 KB of source, several CPU minutes to compile).
MAX_STATES = 16


def cache_dir() -> Path:
    """Folder of the generated sources (``HIGS_KERNEL_CACHE`` or the user cache folder)."""
    env = os.environ.get("HIGS_KERNEL_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "higs" / "kernels"


def _sum(terms: list[str]) -> str:
    """Balanced sum (short dependency chains, same order as the MEMS kernel for 4 + 2 terms)."""
    if len(terms) == 1:
        return terms[0]
    if len(terms) == 2:
        return f"{terms[0]} + {terms[1]}"
    h = 1 << ((len(terms) - 1).bit_length() - 1)
    return f"({_sum(terms[:h])}) + ({_sum(terms[h:])})"


def block_len(p: int, lanes: int) -> int:
    """Samples per metrics block: the y buffer stays within ~16 KB (L1)."""
    return max(8, 2048 // max(1, p * lanes))


def source(n: int, m: int, p: int, ctype: int, delay: int, contract: bool, L: int) -> str:
    """Python source of the chunk kernel ``chunk`` for one loop shape and ``L`` lanes."""
    from higs_cli.sim.codegen_blocked import lane_offsets  # the work-array layout both generators use

    c = 2 if ctype == 2 else m
    rows = ([f"x{i}" for i in range(n)] + [f"y{i}" for i in range(p)] + [f"h{i}" for i in range(c)]
            + [f"k{i}" for i in range(c)] + [f"t{i}" for i in range(c)]
            + [f"{nm}{i}" for i in range(p) for nm in ("iae", "over", "peak", "last", "lv", "bd", "sg")]
            + ["okf"] + [f"r{s}_{i}" for s in range(delay + 1 if delay else 0) for i in range(m)])
    off = lane_offsets(rows, L)
    YB = len(rows) * L
    lines: list[str] = []

    def emit(depth, s):
        lines.append("    " * depth + s)

    def at(nm):
        return f"W[{off[nm]} + l]"

    fm = '{"contract"}' if contract else "False"
    emit(0, "import numpy as np")
    emit(0, "from numba import njit")
    emit(0, "")
    emit(0, f"@njit(cache=True, nogil=True, fastmath={fm})")
    emit(0, "def chunk(Ad, Bd, C, bw, K, TOm, limit, xinit, seg, lev, band, sgn, ybound, T, B,")
    emit(0, "          o_settle, o_over, o_iae, o_peak, o_div, o_settled):")
    for i in range(n):
        for j in range(n):
            emit(1, f"a{i}_{j} = Ad[{i}, {j}]")
        for j in range(m):
            emit(1, f"b{i}_{j} = Bd[{i}, {j}]")
    for i in range(p):
        for j in range(n):
            emit(1, f"c{i}_{j} = C[{i}, {j}]")
    for i in range(m):
        emit(1, f"lim{i} = limit[{i}]")
    emit(1, "tiny = 1e-290 * ybound if ybound < 1e200 else 0.0")
    emit(1, f"W = np.zeros({YB} + B * {p * L})")
    emit(1, f"settle = np.zeros(({p}, {L}))")
    emit(1, f"settled = np.ones(({p}, {L}), np.bool_)")
    emit(1, f"for l in range({L}):")
    for i in range(n):
        emit(2, f"{at(f'x{i}')} = xinit[{i}]")
    for i in range(p):
        emit(2, f"{at(f'y{i}')} = {_sum([f'c{i}_{j} * xinit[{j}]' for j in range(n)])}")
    for i in range(c):
        emit(2, f"{at(f'k{i}')} = K[{i}, l]")
        emit(2, f"{at(f't{i}')} = TOm[{i}, l]")
    emit(2, f"{at('okf')} = 1.0")
    emit(1, "for si in range(seg.size - 1):")
    emit(2, "ks = seg[si]")
    emit(2, "ke = seg[si + 1]")
    emit(2, f"for l in range({L}):")
    for i in range(p):
        emit(3, f"{at(f'lv{i}')} = lev[si, {i}, l]")
        emit(3, f"{at(f'bd{i}')} = band[si, {i}, l]")
        emit(3, f"{at(f'sg{i}')} = sgn[si, {i}, l]")
        emit(3, f"{at(f'last{i}')} = ks - 1.0")
    emit(2, "k = ks")
    emit(2, "while k < ke:")
    emit(3, "nb = min(B, ke - k)")
    emit(3, "for kk in range(nb):")
    emit(4, "kg = k + kk")
    emit(4, f"yo = {YB} + kk * {p * L}")
    emit(4, "if kg % 32 == 0:  # keep decayed states out of slow subnormal arithmetic (see kernels.py)")
    emit(5, f"for l in range({L}):")
    for nm in [f"x{i}" for i in range(n)] + [f"h{i}" for i in range(c)]:
        emit(6, f"if abs({at(nm)}) < tiny:")
        emit(7, f"{at(nm)} = 0.0")
    for i in range(n):
        emit(4, f"w{i} = bw[kg, {i}]")
    if delay > 0:
        emit(4, f"slot = kg % {delay + 1}")
        emit(4, f"rd = (kg + 1) % {delay + 1}")
        emit(4, f"wo = {off['r0_0']} + slot * {m * L}")
        emit(4, f"ro = {off['r0_0']} + rd * {m * L}")
    emit(4, f"for l in range({L}):")
    for i in range(n):
        emit(5, f"xs{i} = {at(f'x{i}')}")
    for i in range(p):
        emit(5, f"ys{i} = {at(f'y{i}')}")
        emit(5, f"W[yo + {i * L} + l] = ys{i}")
    for i in range(c):
        emit(5, f"hs{i} = {at(f'h{i}')}")
    sat_src = [f"hs{i}" for i in range(m)] if ctype == 1 else ["hs1"]
    for i in range(m):
        emit(5, f"u{i} = min(max({sat_src[i]}, -lim{i}), lim{i})")
        if delay > 0:
            emit(5, f"W[wo + {i * L} + l] = u{i}")
            emit(5, f"u{i} = W[ro + {i * L} + l]")
    for i in range(n):
        ax = _sum([f"a{i}_{j} * xs{j}" for j in range(n)])
        bu = " + ".join([f"b{i}_{j} * u{j}" for j in range(m)] + [f"w{i}"])
        emit(5, f"n{i} = ({ax}) + ({bu})")
    for i in range(p):
        emit(5, f"z{i} = {_sum([f'c{i}_{j} * n{j}' for j in range(n)])}")
    emit_higs(emit, at, ctype, c)
    for i in range(n):
        emit(5, f"{at(f'x{i}')} = n{i}")
    for i in range(p):
        emit(5, f"{at(f'y{i}')} = z{i}")
    emit_metrics_and_end(emit, at, p, L, YB)
    return "\n".join(lines) + "\n"


def emit_higs(emit, at, ctype: int, c: int) -> None:
    """HIGS update of one lane from ``hs*`` (state), ``ys*`` (y now) and ``z*`` (y next)."""
    if ctype == 1:
        for i in range(c):
            emit(5, f"q{i} = {at(f'k{i}')} * z{i}")
            emit(5, f"{at(f'h{i}')} = min(max(hs{i} + {at(f't{i}')} * ys{i}, min(0.0, q{i})), max(0.0, q{i}))")
    else:
        emit(5, f"q0 = {at('k0')} * z0")
        emit(5, f"v1 = min(max(hs0 + {at('t0')} * ys0, min(0.0, q0)), max(0.0, q0))")
        emit(5, f"q1 = {at('k1')} * v1")
        emit(5, f"{at('h1')} = min(max(hs1 + {at('t1')} * hs0, min(0.0, q1)), max(0.0, q1))")
        emit(5, f"{at('h0')} = v1")


def emit_metrics_and_end(emit, at, p: int, L: int, YB: int) -> None:
    """Metrics pass over the block buffer of y (at ``YB``), segment ends and the outputs."""
    emit(3, "for kk in range(nb):  # metrics of the block, from the buffer")
    emit(4, "kf1 = k + kk + 1.0")
    emit(4, f"yo = {YB} + kk * {p * L}")
    emit(4, f"for l in range({L}):")
    for i in range(p):
        emit(5, f"yv{i} = W[yo + {i * L} + l]")
        emit(5, f"d{i} = yv{i} - {at(f'lv{i}')}")
        emit(5, f"a{i} = abs(d{i})")
        emit(5, f"{at(f'iae{i}')} += a{i} * T")
        # selects, not max((a > bd) * kf1 - 1) or a product of flags: the same values (k only
        # grows), but LLVM vectorizes selects cheaply (measured 1.27-1.34x on the MEMS sweep kernel)
        emit(5, f"{at(f'last{i}')} = kf1 - 1.0 if a{i} > {at(f'bd{i}')} else {at(f'last{i}')}")
        emit(5, f"{at(f'over{i}')} = max({at(f'over{i}')}, {at(f'sg{i}')} * d{i})")
        emit(5, f"{at(f'peak{i}')} = max({at(f'peak{i}')}, abs(yv{i}))")
    inside = " & ".join(f"(abs(yv{i}) <= ybound)" for i in range(p))
    emit(5, f"{at('okf')} = {at('okf')} if {inside} else 0.0")
    emit(3, "k += nb")
    emit(2, f"for l in range({L}):")
    for i in range(p):
        emit(3, f"if {at(f'bd{i}')} >= 0.0:")
        emit(4, f"settle[{i}, l] = max(settle[{i}, l], ({at(f'last{i}')} + 1.0 - ks) * T)")
        emit(4, f"if {at(f'last{i}')} >= ke - 1:")
        emit(5, f"settled[{i}, l] = False")
    emit(1, f"for l in range({L}):")
    ok_end = " and ".join(f"abs({at(f'y{i}')}) <= ybound" for i in range(p))
    emit(2, f"o_div[l] = {at('okf')} == 0.0 or not ({ok_end})")
    for i in range(p):
        emit(2, f"o_settle[l, {i}] = settle[{i}, l]")
        emit(2, f"o_over[l, {i}] = {at(f'over{i}')}")
        emit(2, f"o_iae[l, {i}] = {at(f'iae{i}')}")
        emit(2, f"o_peak[l, {i}] = {at(f'peak{i}')}")
        emit(2, f"o_settled[l, {i}] = settled[{i}, l]")


_LOADED: dict[tuple, object] = {}


def _write(folder: Path, name: str, src: str) -> Path:
    path = folder / f"{name}.py"
    if not path.exists() or path.read_text() != src:
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f".{name}.{os.getpid()}.tmp"
        tmp.write_text(src)
        os.replace(tmp, path)   # atomic: a parallel process never imports half a file
    return path


def kernel_kind(n: int) -> str:
    """``"unrolled"`` for up to ``MAX_STATES`` states, ``"blocked"`` (loops over the state index) above."""
    return "unrolled" if n <= MAX_STATES else "blocked"


def chunk_kernel(n: int, m: int, p: int, ctype: int, delay: int, lanes: int, contract: bool = False,
                 kind: str | None = None):
    """The generated chunk kernel for this shape (written and imported on first use).

    ``kind``: ``"unrolled"`` or ``"blocked"`` (:mod:`higs_cli.sim.codegen_blocked`); by default
    :func:`kernel_kind` of ``n``.
    """
    kind = kind or kernel_kind(n)
    key = (n, m, p, ctype, delay, contract, lanes)
    fn = _LOADED.get(key + (kind,))
    if fn is not None:
        return fn
    if kind == "blocked":
        from higs_cli.sim import codegen_blocked

        src = codegen_blocked.source(*key)
    else:
        src = source(*key)
    tag = hashlib.sha1(src.encode()).hexdigest()[:10]
    pre = "higs_sweepb" if kind == "blocked" else "higs_sweep"
    name = f"{pre}_n{n}m{m}p{p}c{ctype}d{delay}L{lanes}{'f' if contract else 'x'}_v{VERSION}_{tag}"
    try:
        path = _write(cache_dir(), name, src)
    except OSError:             # read-only home: a private temporary folder (no reuse across processes)
        import tempfile

        path = _write(Path(tempfile.mkdtemp(prefix="higs-kernels-")), name, src)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod     # numba's cache locates the function through its module
    spec.loader.exec_module(mod)
    _LOADED[key + (kind,)] = mod.chunk
    return mod.chunk
