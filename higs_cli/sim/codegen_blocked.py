"""Register-blocked sweep chunk kernels for plants too large to unroll (generated per loop shape).

The fully unrolled kernels of :mod:`higs_cli.sim.codegen_kernels` grow as n^2 in source and faster in
compile time (44 states: minutes). Here the products ``A x``, ``B u`` and ``C x`` keep their loops
over the state index: a tile of ``ROWS`` output rows times ``COLS`` input rows is one lane loop
(lanes innermost, each run's rows at constant distances in one flat work array), so LLVM
vectorizes across runs while the ``ROWS x COLS`` coefficients stay in registers. ``[Ad Bd]`` and
``C`` are copied once per chunk into flat arrays tile after tile, zero padded to whole tiles (the
padding rows of the work array hold zeros, so a padded term adds an exact 0). Per-output and
per-channel code are loops as well, so the source grows with neither n nor the channel count and
the compile time stays bounded (measured: about that of the unrolled 4-state kernel).

Each sum runs in the order of the loop kernel :func:`higs_cli.sim.kernels_batch._chunk` (``w``, then
``A[i, 0] x_0``, ``A[i, 1] x_1``, ..., then ``B[i, 0] u_0``, ...; ``C`` from 0.0), without
contraction: for runs that do not diverge the results are the loop kernel's bit for bit.
The metrics pass over a block buffer of y computes what the unrolled kernels' does, one output
at a time.
"""

from __future__ import annotations

ROWS = 4   # output rows per tile (accumulators per lane)
COLS = 4   # input rows per tile (coefficients per output row held in registers)


def lane_offsets(names: list[str], L: int) -> dict[str, int]:
    """Offsets of the lane rows in the one flat work array (constant offsets: LLVM sees that
    rows never overlap, so it vectorizes without run-time alias checks)."""
    return {nm: i * L for i, nm in enumerate(names)}


def _ceil(a: int, b: int) -> int:
    return -(-a // b)


def _pack(emit, name, rows, cols, mats):
    """Emit code that copies the matrices ``mats`` (side by side: ``rows`` x ``cols`` in all) into
    the flat array ``name``, tile after tile (``ROWS x COLS`` each, zero padded): the kernel then
    reads each tile's coefficients from consecutive addresses."""
    R, J = ROWS, COLS
    ncb = _ceil(cols, J)
    emit(1, f"{name} = np.zeros({_ceil(rows, R) * ncb * R * J})")
    emit(1, f"for i in range({rows}):")
    emit(2, f"for j in range({cols}):")
    j0 = 0
    for k, (mat, w) in enumerate(mats):
        if len(mats) > 1:
            emit(3, "else:" if k == len(mats) - 1 else f"{'if' if k == 0 else 'elif'} j < {j0 + w}:")
        emit(3 + (len(mats) > 1), f"v = {mat}[i, j - {j0}]")
        j0 += w
    emit(3, f"{name}[(((i // {R}) * {ncb} + j // {J}) * {R} + i % {R}) * {J} + j % {J}] = v")


def _product(emit, d, L, P, out, src, rows, cols):
    """Emit ``out`` rows += tiles of ``P`` times the ``src`` rows (all lanes), each sum left to
    right in the column index; rows and columns padded to whole tiles."""
    R, J = ROWS, COLS
    nrb, ncb = _ceil(rows, R), _ceil(cols, J)
    emit(d, f"for ib in range({nrb}):")
    emit(d + 1, f"oo = {out} + ib * {R * L}")
    emit(d + 1, f"for jb in range({ncb}):")
    emit(d + 2, f"t = (ib * {ncb} + jb) * {R * J}")
    for r in range(R):
        for c in range(J):
            emit(d + 2, f"f{r}_{c} = {P}[t + {r * J + c}]")
    emit(d + 2, f"so = {src} + jb * {J * L}")
    emit(d + 2, f"for l in range({L}):")
    for c in range(J):
        emit(d + 3, f"v{c} = W[so + {c * L} + l]")
    for r in range(R):
        terms = " + ".join(f"f{r}_{c} * v{c}" for c in range(J))
        emit(d + 3, f"W[oo + {r * L} + l] = W[oo + {r * L} + l] + {terms}")


OUT = ("y", "iae", "over", "peak", "last", "lv", "bd", "sg")   # rows of one output, in this order
CH = ("h", "k", "t")                                           # rows of one HIGS channel


def source(n: int, m: int, p: int, ctype: int, delay: int, contract: bool, L: int) -> str:
    """Python source of the blocked chunk kernel ``chunk`` (same signature as the unrolled one).

    Per-output and per-channel code are loops too (their rows at a constant stride), so the
    source does not grow with the number of channels either: numba's type inference, most of
    the compile time, grows with the number of statements.
    """
    c = 2 if ctype == 2 else m
    R, J = ROWS, COLS
    nn = max(_ceil(n, R) * R, _ceil(n, J) * J)      # x+ rows, padded (the C tiles read them as columns)
    # x and u side by side (the columns of [Ad Bd]), zero rows up to whole tiles; then x+ and z
    rows = ([f"x{i}" for i in range(n)] + [f"u{i}" for i in range(m)]
            + [f"pad{i}" for i in range(_ceil(n + m, J) * J - n - m)] + [f"n{i}" for i in range(nn)]
            + [f"z{i}" for i in range(_ceil(p, R) * R)] + [f"{nm}{i}" for i in range(p) for nm in OUT]
            + [f"{nm}{i}" for i in range(c) for nm in CH]
            + ["okf"] + [f"r{s}_{i}" for s in range(delay + 1 if delay else 0) for i in range(m)])
    off = lane_offsets(rows, L)
    g = dict(L=L, YB=len(rows) * L, OX=off["x0"], ON=off["n0"], OZ=off["z0"], OU=off["u0"], OO=off["y0"],
             OC=off["h0"], OK=off["okf"], SO=len(OUT) * L, SC=len(CH) * L, n=n, m=m, p=p, c=c,
             R0=off.get("r0_0", 0))
    lines: list[str] = []

    def emit(depth, s):
        lines.append("    " * depth + s.format(**g))

    fm = '{{"contract"}}' if contract else "False"     # emit() formats every line with g
    emit(0, "import numpy as np")
    emit(0, "from numba import njit")
    emit(0, "")
    emit(0, f"@njit(cache=True, nogil=True, fastmath={fm})")
    emit(0, "def step(W, P, Q, bw, limit, kg, yo, tiny):")
    _step(emit, n, m, p, c, ctype, delay, L)
    emit(0, "")
    emit(0, "")
    emit(0, f"@njit(cache=True, nogil=True, fastmath={fm})")
    emit(0, "def chunk(Ad, Bd, C, bw, K, TOm, limit, xinit, seg, lev, band, sgn, ybound, T, B,")
    emit(0, "          o_settle, o_over, o_iae, o_peak, o_div, o_settled):")
    emit(1, "tiny = 1e-290 * ybound if ybound < 1e200 else 0.0")
    _pack(emit, "P", n, n + m, [("Ad", n), ("Bd", m)])
    _pack(emit, "Q", p, n, [("C", n)])
    emit(1, "W = np.zeros({YB} + B * {p} * {L})")
    emit(1, "settle = np.zeros(({p}, {L}))")
    emit(1, "settled = np.ones(({p}, {L}), np.bool_)")
    emit(1, "for i in range({n}):")
    emit(2, "for l in range({L}):")
    emit(3, "W[{OX} + i * {L} + l] = xinit[i]")
    emit(1, "for i in range({p}):")
    emit(2, "s = 0.0")
    emit(2, "for j in range({n}):")
    emit(3, "s += C[i, j] * xinit[j]")
    emit(2, "for l in range({L}):")
    emit(3, "W[{OO} + i * {SO} + l] = s")
    emit(1, "for i in range({c}):")
    emit(2, "for l in range({L}):")
    emit(3, "W[{OC} + i * {SC} + {L} + l] = K[i, l]")
    emit(3, "W[{OC} + i * {SC} + 2 * {L} + l] = TOm[i, l]")
    emit(1, "for l in range({L}):")
    emit(2, "W[{OK} + l] = 1.0")
    emit(1, "for si in range(seg.size - 1):")
    emit(2, "ks = seg[si]")
    emit(2, "ke = seg[si + 1]")
    emit(2, "for i in range({p}):")
    emit(3, "ob = {OO} + i * {SO}")
    emit(3, "for l in range({L}):")
    emit(4, "W[ob + 5 * {L} + l] = lev[si, i, l]")
    emit(4, "W[ob + 6 * {L} + l] = band[si, i, l]")
    emit(4, "W[ob + 7 * {L} + l] = sgn[si, i, l]")
    emit(4, "W[ob + 4 * {L} + l] = ks - 1.0")
    emit(2, "k = ks")
    emit(2, "while k < ke:")
    emit(3, "nb = min(B, ke - k)")
    emit(3, "for kk in range(nb):")
    emit(4, "step(W, P, Q, bw, limit, k + kk, {YB} + kk * {p} * {L}, tiny)")
    _metrics(emit)
    return "\n".join(lines) + "\n"


def _metrics(emit):
    """Metrics of the block from the y buffer (the unrolled kernels' pass, one output at a time),
    segment ends and the outputs."""
    emit(3, "for kk in range(nb):  # metrics of the block, from the buffer")
    emit(4, "kf1 = k + kk + 1.0")
    emit(4, "for i in range({p}):")
    emit(5, "ob = {OO} + i * {SO}")
    emit(5, "yb = {YB} + (kk * {p} + i) * {L}")
    emit(5, "for l in range({L}):")
    emit(6, "yv = W[yb + l]")
    emit(6, "d = yv - W[ob + 5 * {L} + l]")
    emit(6, "a = abs(d)")
    emit(6, "W[ob + {L} + l] += a * T")
    emit(6, "W[ob + 4 * {L} + l] = kf1 - 1.0 if a > W[ob + 6 * {L} + l] else W[ob + 4 * {L} + l]")
    emit(6, "W[ob + 2 * {L} + l] = max(W[ob + 2 * {L} + l], W[ob + 7 * {L} + l] * d)")
    emit(6, "W[ob + 3 * {L} + l] = max(W[ob + 3 * {L} + l], abs(yv))")
    emit(6, "W[{OK} + l] = W[{OK} + l] if abs(yv) <= ybound else 0.0")
    emit(3, "k += nb")
    emit(2, "for i in range({p}):")
    emit(3, "ob = {OO} + i * {SO}")
    emit(3, "for l in range({L}):")
    emit(4, "if W[ob + 6 * {L} + l] >= 0.0:")
    emit(5, "settle[i, l] = max(settle[i, l], (W[ob + 4 * {L} + l] + 1.0 - ks) * T)")
    emit(5, "if W[ob + 4 * {L} + l] >= ke - 1:")
    emit(6, "settled[i, l] = False")
    emit(1, "for l in range({L}):")
    emit(2, "ok = W[{OK} + l] != 0.0")
    emit(2, "for i in range({p}):")
    emit(3, "ok = ok and abs(W[{OO} + i * {SO} + l]) <= ybound")
    emit(2, "o_div[l] = not ok")
    emit(1, "for i in range({p}):")
    emit(2, "ob = {OO} + i * {SO}")
    emit(2, "for l in range({L}):")
    emit(3, "o_settle[l, i] = settle[i, l]")
    emit(3, "o_over[l, i] = W[ob + 2 * {L} + l]")
    emit(3, "o_iae[l, i] = W[ob + {L} + l]")
    emit(3, "o_peak[l, i] = W[ob + 3 * {L} + l]")
    emit(3, "o_settled[l, i] = settled[i, l]")


def _step(emit, n, m, p, c, ctype, delay, L):
    """One sample of all lanes (sample ``kg``, y buffer row ``yo``): y to the buffer, u,
    x+ = w + A x + B u, z = C x+, HIGS update, x = x+."""
    emit(1, "if kg % 32 == 0:  # keep decayed states out of slow subnormal arithmetic (see kernels.py)")
    emit(2, "for i in range({n}):")
    emit(3, "for l in range({L}):")
    emit(4, "if abs(W[{OX} + i * {L} + l]) < tiny:")
    emit(5, "W[{OX} + i * {L} + l] = 0.0")
    emit(2, "for i in range({c}):")
    emit(3, "for l in range({L}):")
    emit(4, "if abs(W[{OC} + i * {SC} + l]) < tiny:")
    emit(5, "W[{OC} + i * {SC} + l] = 0.0")
    emit(1, "for i in range({p}):")
    emit(2, "for l in range({L}):")
    emit(3, "W[yo + i * {L} + l] = W[{OO} + i * {SO} + l]")
    if delay > 0:
        emit(1, f"wo = {{R0}} + (kg % {delay + 1}) * {{m}} * {{L}}")
        emit(1, f"ro = {{R0}} + ((kg + 1) % {delay + 1}) * {{m}} * {{L}}")
    # ctype 1: u_i from h_i; cascade (m = 1): u from the second stage h_1
    src = "{OC} + i * {SC}" if ctype == 1 else "{OC} + {SC}"
    emit(1, "for i in range({m}):")
    emit(2, "lim = limit[i]")
    emit(2, "for l in range({L}):")
    emit(3, f"u = min(max(W[{src} + l], -lim), lim)")
    if delay > 0:
        emit(3, "W[wo + i * {L} + l] = u")
        emit(3, "u = W[ro + i * {L} + l]")
    emit(3, "W[{OU} + i * {L} + l] = u")
    emit(1, "for i in range({n}):")
    emit(2, "wi = bw[kg, i]")
    emit(2, "for l in range({L}):")
    emit(3, "W[{ON} + i * {L} + l] = wi")
    _product(emit, 1, L, "P", "{ON}", "{OX}", n, n + m)
    emit(1, f"for i in range({_ceil(p, ROWS) * ROWS * L}):")
    emit(2, "W[{OZ} + i] = 0.0")
    _product(emit, 1, L, "Q", "{OZ}", "{ON}", p, n)
    if ctype == 1:   # h+ = projection of h + T omega_h y onto the sector between 0 and k_h y+
        emit(1, "for i in range({c}):")
        emit(2, "ob = {OO} + i * {SO}")
        emit(2, "cb = {OC} + i * {SC}")
        emit(2, "for l in range({L}):")
        emit(3, "z = W[{OZ} + i * {L} + l]")
        emit(3, "q = W[cb + {L} + l] * z")
        emit(3, "W[cb + l] = min(max(W[cb + l] + W[cb + 2 * {L} + l] * W[ob + l], min(0.0, q)), max(0.0, q))")
    else:            # cascade: stage 1 from y, stage 2 from stage 1's state (as in the unrolled kernel)
        emit(1, "for l in range({L}):")
        emit(2, "z = W[{OZ} + l]")
        emit(2, "hs0 = W[{OC} + l]")
        emit(2, "q0 = W[{OC} + {L} + l] * z")
        emit(2, "v1 = min(max(hs0 + W[{OC} + 2 * {L} + l] * W[{OO} + l], min(0.0, q0)), max(0.0, q0))")
        emit(2, "q1 = W[{OC} + {SC} + {L} + l] * v1")
        emit(2, "W[{OC} + {SC} + l] = min(max(W[{OC} + {SC} + l] + W[{OC} + {SC} + 2 * {L} + l] * hs0, "
             "min(0.0, q1)), max(0.0, q1))")
        emit(2, "W[{OC} + l] = v1")
    emit(1, "for i in range({p}):")
    emit(2, "for l in range({L}):")
    emit(3, "W[{OO} + i * {SO} + l] = W[{OZ} + i * {L} + l]")
    emit(1, "for i in range({n} * {L}):")
    emit(2, "W[{OX} + i] = W[{ON} + i]")
