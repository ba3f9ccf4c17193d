"""Parameter sweeps: thousands of sampled HIGS runs on one plant, metrics only.

``sweep`` is what ``higs design`` calls for its omega_h sweep. It runs the loop of
:func:`higs_cli.sim.discrete.simulate_discrete` (same arithmetic: each run's output is the single
run's bit for bit) in the generic lock-step kernel :func:`higs_cli.sim.kernels.sweep_chunk` and
computes the metrics of :mod:`higs_cli.sim.metrics` on the fly against the analytic settled levels
(the loop's DC steady state in gain mode), without storing trajectories. Memory is
O(runs x segments x outputs).

Runs are grouped in chunks of ``lanes`` runs (:func:`lanes_for`); a chunk's runs advance in lock
step with the lane index innermost, so the compiler vectorizes across runs (one run is a serial
dependency chain; many independent runs are not). A thread pool spreads the chunks over the cores
(the kernel releases the GIL).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from higs_cli.errors import ArgumentError, InputError
from higs_cli.lti import dc_gain
from higs_cli.plant import Implementation, StateSpace
from higs_cli.sim.scenarios import Scenario

# Lanes per chunk, widest first: wider amortizes each lane loop's fixed cost (one thread ran 256 MEMS
# lanes 2x faster per lane than 64, measured on AVX-512 code), padding wastes runs, and a chunk is one
# thread's work, so the width leaves every thread a chunk when the runs allow it.
LANE_WIDTHS = (256, 128, 64, 32, 16, 8)


def lanes_for(runs: int, threads: int = 1) -> int:
    """Chunk width for a sweep of ``runs`` runs on ``threads`` threads: the widest that pads at most a
    quarter of the runs and gives every thread a chunk; if none does, the widest that pads at most a
    quarter (the width changes only the speed: each lane is a run of its own)."""
    fits = [L for L in LANE_WIDTHS if -(-runs // L) * L - runs <= runs // 4]
    for L in fits:
        if -(-runs // L) >= threads:
            return L
    return fits[0] if fits else LANE_WIDTHS[-1]


@dataclass(frozen=True)
class SweepResult:
    """Per run (rows) and output (columns); NaN where a run diverged or nothing was measured."""

    k_h: np.ndarray              # (N, c)
    omega_h: np.ndarray          # (N, c)
    settling_time_s: np.ndarray  # (N, p) worst 2 % settling time over the edges
    overshoot_pct: np.ndarray    # (N, p)
    iae: np.ndarray              # (N, p)
    peak: np.ndarray             # (N, p)
    diverged: np.ndarray         # (N,) bool
    settled: np.ndarray          # (N, p) bool: every edge settled within its segment
    steps: int                   # samples per run
    sample_rate_hz: float

    @property
    def sim_steps(self) -> int:
        return int(self.steps * self.k_h.shape[0])

    def to_dict(self) -> dict[str, Any]:
        return {f: getattr(self, f) for f in self.__dataclass_fields__}


def settled_levels(G0: np.ndarray, ctrl_type: str | None, k_h: np.ndarray, w_seg: np.ndarray,
                   limit: np.ndarray) -> np.ndarray:
    """Steady output for each constant segment input (S, m) -> (S, p).

    The HIGS loop at rest is in gain mode (integrating a nonzero constant error would leave the
    sector), so ``y = G0 (sat(K y) + w)``; without saturation this is linear.
    """
    if ctrl_type is None:
        return w_seg @ G0.T
    k = np.asarray(k_h, float)
    K = np.array([[k[0] * k[1]]]) if ctrl_type == "cascade_higs" else np.diag(k)
    lin = np.linalg.solve(np.eye(G0.shape[0]) - G0 @ K, G0 @ w_seg.T).T
    if np.all(np.isinf(limit)):
        return lin
    from scipy.optimize import fsolve

    out = np.empty_like(lin)
    for s, (wv, y0) in enumerate(zip(w_seg, lin)):
        def f(yv, wv=wv):
            return yv - G0 @ (np.clip(K @ yv, -limit, limit) + wv)
        out[s] = fsolve(f, y0, xtol=1e-13)
    return out


def sweep(ss: StateSpace, ctrl_type: str, k_h: np.ndarray, omega_h: np.ndarray, scenario: Scenario,
          implementation: Implementation, *, threads: int | None = None) -> SweepResult:
    """Run one sampled simulation per row of ``k_h``/``omega_h`` (shape (N, c)), in parallel.

    Parameters
    ----------
    ctrl_type : {"higs", "multi_higs", "cascade_higs"}
    threads : worker threads (default: all cores).
    """
    from higs_cli.controller import Controller
    from higs_cli.sim.metrics import edge_arrays, segment_inputs, segment_starts, truncated_last
    from higs_cli.sim.sampled import sampled_loop, t_omega_h

    if ctrl_type not in ("higs", "multi_higs", "cascade_higs"):
        raise ArgumentError("ctrl_type", f"expected higs, multi_higs or cascade_higs, got {ctrl_type!r}")
    if scenario.kind == "initial":
        raise ArgumentError("scenario", "the sweep measures input edges: use pulse, step, sine, chirp or file")
    k_h = np.atleast_2d(np.asarray(k_h, float))
    omega_h = np.atleast_2d(np.asarray(omega_h, float))
    if k_h.shape != omega_h.shape or k_h.shape[0] == 0:
        raise InputError("sweep", "omega_h", f"expected the shape of k_h {k_h.shape}, got {omega_h.shape}")
    if np.any(~np.isfinite(k_h)) or np.any(k_h <= 0) or np.any(~np.isfinite(omega_h)) or np.any(omega_h < 0):
        raise InputError("sweep", "k_h/omega_h", "expected finite k_h > 0 and omega_h >= 0")
    ref = Controller(type=ctrl_type, k_h=tuple(k_h[0]), omega_h=tuple(omega_h[0]))
    loop = sampled_loop(ss, ref, scenario, implementation)
    w, T, limit = loop.w, loop.T, loop.limit
    R, c = k_h.shape
    p = ss.n_outputs
    G0 = dc_gain(ss)
    seg = segment_starts(w, scenario)
    w_seg = segment_inputs(w, seg)
    S = seg.size - 1
    n_threads = (os.cpu_count() or 1) if threads is None else max(1, int(threads))
    lanes = lanes_for(R, n_threads)
    Rp = -(-R // lanes) * lanes
    pad = np.r_[np.arange(R), np.full(Rp - R, R - 1)].astype(np.int64)
    lev = np.zeros((Rp, S, p))
    band = -np.ones((Rp, S, p))
    sgn = np.zeros((Rp, S, p))
    if scenario.kind in ("pulse", "step"):
        cache: dict[tuple, tuple] = {}
        skip = truncated_last(seg, w, scenario, T)
        for r in range(R):
            key = tuple(k_h[r])
            if key not in cache:
                L = settled_levels(G0, ctrl_type, k_h[r], w_seg, limit)
                cache[key] = (L,) + edge_arrays(L, scenario, skip_last=skip)
            lev[r], band[r], sgn[r] = cache[key]
        lev[R:], band[R:], sgn[R:] = lev[R - 1], band[R - 1], sgn[R - 1]
    K = k_h[pad]
    t_om = t_omega_h(implementation.sample_rate_hz, omega_h[pad])
    o = {name: np.zeros((Rp, p)) for name in ("settle", "over", "iae", "peak")}
    o_div = np.zeros(Rp, np.bool_)
    o_settled = np.ones((Rp, p), np.bool_)
    run_chunks(loop, K, t_om, seg, lev, band, sgn, o, o_div, o_settled, lanes, n_threads)
    div = o_div[:R]
    measured = band[:R].max(axis=1) >= 0  # (R, p): some edge measured
    def clean(a, mask=None):
        a = a[:R].copy()
        if mask is not None:
            a[~mask] = np.nan
        a[div] = np.nan
        return a
    return SweepResult(k_h=k_h, omega_h=omega_h, settling_time_s=clean(o["settle"], measured),
                       overshoot_pct=clean(o["over"], measured), iae=clean(o["iae"]), peak=clean(o["peak"]),
                       diverged=div.copy(), settled=o_settled[:R] & measured & ~div[:, None],
                       steps=loop.samples, sample_rate_hz=float(implementation.sample_rate_hz))


def run_chunks(loop, K, t_om, seg, lev, band, sgn, o, o_div, o_settled, lanes: int, threads: int) -> None:
    """All runs of a sweep: K, t_om (R, c) gains and T omega_h; lev, band, sgn (R, S, p); R a multiple of ``lanes``;
    outputs written into ``o`` (settle, over, iae, peak: (R, p)), ``o_div``, ``o_settled``.

    One back end for every plant size: the generic :func:`higs_cli.sim.kernels.sweep_chunk` (a
    kernel unrolled per shape measured slower than its tiled products, at 4, 6 and 20 states).
    It releases the GIL (``nogil``), so a plain thread pool spreads the chunks over the cores.
    """
    from concurrent.futures import ThreadPoolExecutor

    from higs_cli.sim.kernels import sweep_chunk

    def lanes_first(a, r0, r1):
        return np.ascontiguousarray(np.moveaxis(a[r0:r1], 0, -1))

    def chunk(ch):
        r0, r1 = ch * lanes, (ch + 1) * lanes
        sweep_chunk(loop.Ad, loop.Bd, loop.C, loop.w, loop.ctype, loop.delay, lanes_first(K, r0, r1),
                    lanes_first(t_om, r0, r1), loop.limit, loop.x0, seg, lanes_first(lev, r0, r1),
                    lanes_first(band, r0, r1), lanes_first(sgn, r0, r1), loop.ybound, loop.T,
                    o["settle"][r0:r1], o["over"][r0:r1], o["iae"][r0:r1], o["peak"][r0:r1],
                    o_div[r0:r1], o_settled[r0:r1])

    nch = K.shape[0] // lanes
    workers = max(1, min(int(threads), nch))
    if workers == 1:
        for ch in range(nch):
            chunk(ch)
        return
    with ThreadPoolExecutor(max_workers=workers) as pool:
        list(pool.map(chunk, range(nch)))
