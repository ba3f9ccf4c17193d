"""The sweep accelerator: lock-step chunk kernels generated per loop shape (up to ``ACCELERATE_MAX_STATES`` states).

An optional back end behind the interface of :func:`higs_cli.sim.batch.sweep`, chosen by the rule of
:func:`higs_cli.sim.sampled.accelerated`; same arguments as the generic
:func:`higs_cli.sim.kernels.sweep_chunk`. The matrix-vector products are unrolled into scalar
expressions over one row of lanes per state (structure of arrays, lane index innermost, all rows in
one flat work array at constant offsets, so LLVM sees that they never overlap), and all of one
sample's dynamics is one lane loop whose values stay in registers. Each segment is cut into blocks
of samples: the dynamics pass writes the block's outputs into a small buffer, a second pass computes
the metrics from it.

The arithmetic per lane is the generic kernel's (the same pairwise sums, ``u = w + sat(x_h)``, the
step :func:`~higs_cli.sim.kernels.integrate_project` and :func:`~higs_cli.sim.kernels.saturate`
imported, the same flush), so the metrics are the generic kernel's bit for bit.
"""

from __future__ import annotations

import hashlib

VERSION = "1"


def block_len(p: int, lanes: int) -> int:
    """Samples per metrics block: the y buffer stays within ~16 KB (L1)."""
    return max(8, 2048 // max(1, p * lanes))


def source(n: int, m: int, p: int, ctype: int, delay: int, L: int) -> str:
    """Python source of the chunk kernel ``chunk`` for one loop shape and ``L`` lanes."""
    from higs_cli.sim.codegen_single import pairs

    c = 2 if ctype == 2 else m
    rows = ([f"x{i}" for i in range(n)] + [f"y{i}" for i in range(p)] + [f"h{i}" for i in range(c)]
            + [f"k{i}" for i in range(c)] + [f"t{i}" for i in range(c)]
            + [f"{nm}{i}" for i in range(p) for nm in ("iae", "over", "peak", "last", "lv", "bd", "sg")]
            + ["okf"] + [f"r{s}_{i}" for s in range(delay + 1 if delay else 0) for i in range(m)])
    off = {nm: i * L for i, nm in enumerate(rows)}
    YB = len(rows) * L
    B = block_len(p, L)
    lines: list[str] = []

    def emit(depth, s):
        lines.append("    " * depth + s)

    def at(nm):
        return f"W[{off[nm]} + l]"

    emit(0, "import numpy as np")
    emit(0, "from numba import njit")
    emit(0, "")
    emit(0, "from higs_cli.sim.kernels import FLUSH_EVERY, integrate_project, saturate")
    emit(0, "")
    emit(0, "")
    emit(0, "@njit(cache=True, nogil=True, fastmath=False)  # no contraction: same bits on every CPU")
    emit(0, "def chunk(Ad, Bd, C, w, ctype_, delay_, K, TOM, limit, xinit, seg, lev, band, sgn, ybound, T,")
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
    emit(1, f"W = np.zeros({YB} + {B} * {p * L})")
    emit(1, f"settle = np.zeros(({p}, {L}))")
    emit(1, f"settled = np.ones(({p}, {L}), np.bool_)")
    for i in range(p):
        emit(1, f"y0_{i} = {pairs([f'c{i}_{j} * xinit[{j}]' for j in range(n)])}")
    emit(1, f"for l in range({L}):")
    for i in range(n):
        emit(2, f"{at(f'x{i}')} = xinit[{i}]")
    for i in range(p):
        emit(2, f"{at(f'y{i}')} = y0_{i}")
    for i in range(c):
        emit(2, f"{at(f'k{i}')} = K[{i}, l]")
        emit(2, f"{at(f't{i}')} = TOM[{i}, l]")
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
    emit(3, f"nb = min({B}, ke - k)")
    emit(3, "for kk in range(nb):")
    emit(4, "kg = k + kk")
    emit(4, f"yo = {YB} + kk * {p * L}")
    emit(4, "if kg % FLUSH_EVERY == 0:")
    emit(5, f"for l in range({L}):")
    for nm in [f"x{i}" for i in range(n)] + [f"h{i}" for i in range(c)]:
        emit(6, f"{at(nm)} = 0.0 if abs({at(nm)}) < tiny else {at(nm)}")
    for i in range(m):
        emit(4, f"w{i} = w[kg, {i}]")
    if delay > 0:
        emit(4, f"wo = {off['r0_0']} + (kg % {delay + 1}) * {m * L}")
        emit(4, f"ro = {off['r0_0']} + ((kg + 1) % {delay + 1}) * {m * L}")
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
        emit(5, f"v{i} = saturate({sat_src[i]}, lim{i})")
        if delay > 0:
            emit(5, f"W[wo + {i * L} + l] = v{i}")
            emit(5, f"v{i} = W[ro + {i * L} + l]")
        emit(5, f"u{i} = w{i} + v{i}")
    for i in range(n):
        ax = pairs([f"a{i}_{j} * xs{j}" for j in range(n)])
        bu = pairs([f"b{i}_{j} * u{j}" for j in range(m)], first=False)
        emit(5, f"n{i} = {ax} + {bu}")
    for i in range(p):
        emit(5, f"z{i} = {pairs([f'c{i}_{j} * n{j}' for j in range(n)])}")
    if ctype == 1:
        for i in range(c):
            emit(5, f"{at(f'h{i}')} = integrate_project(hs{i}, {at(f't{i}')}, ys{i}, {at(f'k{i}')} * z{i})[0]")
    else:
        emit(5, f"g1 = integrate_project(hs0, {at('t0')}, ys0, {at('k0')} * z0)[0]")
        emit(5, f"{at('h1')} = integrate_project(hs1, {at('t1')}, hs0, {at('k1')} * g1)[0]")
        emit(5, f"{at('h0')} = g1")
    for i in range(n):
        emit(5, f"{at(f'x{i}')} = n{i}")
    for i in range(p):
        emit(5, f"{at(f'y{i}')} = z{i}")
    emit(3, "for kk in range(nb):  # metrics of the block, from the buffer")
    emit(4, "kf = float(k + kk)")
    emit(4, f"yo = {YB} + kk * {p * L}")
    emit(4, f"for l in range({L}):")
    for i in range(p):
        emit(5, f"yv{i} = W[yo + {i * L} + l]")
        emit(5, f"d{i} = yv{i} - {at(f'lv{i}')}")
        emit(5, f"a{i} = abs(d{i})")
        emit(5, f"{at(f'iae{i}')} += a{i} * T")
        emit(5, f"{at(f'last{i}')} = kf if a{i} > {at(f'bd{i}')} else {at(f'last{i}')}")
        emit(5, f"ov{i} = {at(f'sg{i}')} * d{i}")
        emit(5, f"{at(f'over{i}')} = ov{i} if ov{i} > {at(f'over{i}')} else {at(f'over{i}')}")
        emit(5, f"pk{i} = abs(yv{i})")
        emit(5, f"{at(f'peak{i}')} = pk{i} if pk{i} > {at(f'peak{i}')} else {at(f'peak{i}')}")
        emit(5, f"{at('okf')} = {at('okf')} if pk{i} <= ybound else 0.0")
    emit(3, "k += nb")
    emit(2, f"for l in range({L}):")
    for i in range(p):
        emit(3, f"if {at(f'bd{i}')} >= 0.0:")
        emit(4, f"settle[{i}, l] = max(settle[{i}, l], ({at(f'last{i}')} + 1.0 - ks) * T)")
        emit(4, f"if {at(f'last{i}')} >= ke - 1:")
        emit(5, f"settled[{i}, l] = False")
    emit(1, f"for l in range({L}):")
    ok_end = " and ".join(f"abs({at(f'y{i}')}) <= ybound" for i in range(p))
    emit(2, f"o_div[l] = not ({at('okf')} != 0.0 and {ok_end})")
    for i in range(p):
        emit(2, f"o_settle[l, {i}] = settle[{i}, l]")
        emit(2, f"o_over[l, {i}] = {at(f'over{i}')}")
        emit(2, f"o_iae[l, {i}] = {at(f'iae{i}')}")
        emit(2, f"o_peak[l, {i}] = {at(f'peak{i}')}")
        emit(2, f"o_settled[l, {i}] = settled[{i}, l]")
    return "\n".join(lines) + "\n"


_LOADED: dict[tuple, object] = {}


def chunk_kernel(n: int, m: int, p: int, ctype: int, delay: int, lanes: int):
    """The generated chunk kernel for this shape and lane count (written and imported on first use)."""
    from higs_cli.sim.codegen_single import load

    key = (n, m, p, ctype, delay, lanes)
    fn = _LOADED.get(key)
    if fn is None:
        src = source(*key)
        tag = hashlib.sha1(src.encode()).hexdigest()[:10]
        fn = _LOADED[key] = load(f"higs_sweep_n{n}m{m}p{p}c{ctype}d{delay}L{lanes}_v{VERSION}_{tag}", src, "chunk")
    return fn
