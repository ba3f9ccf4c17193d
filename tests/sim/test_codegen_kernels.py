"""Generated sweep kernels (higs_cli.sim.codegen_kernels, codegen_blocked) against the loop kernel and
single runs.

Bit-identical where the arithmetic is the same (the generated 4-state 2x2 kernel and the
hand-written ``_chunk_n4m2``; the register-blocked kernels and the loop kernel ``_chunk``),
round-off otherwise (the unrolled kernels against ``_chunk``, and the single-run engine, sum in
another order).
"""

from __future__ import annotations

import numpy as np
import pytest

from higs_cli.controller import Controller
from higs_cli.plant import Implementation, Plant, StateSpace
from higs_cli.sim import Scenario, simulate, sweep
from higs_cli.sim import codegen_kernels as cg
from higs_cli.sim import kernels_batch as kb


def _modal(n_modes, m, seed):
    """Collocated modal plant (negative imaginary): y = sum_i b_i b_i^T / (s^2 + 2 z w s + w^2) u."""
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * np.sort(rng.uniform(40, 400, n_modes))
    n = 2 * n_modes
    A = np.zeros((n, n))
    Bm = rng.uniform(0.3, 1.0, (n_modes, m))
    B = np.zeros((n, m))
    for i, wi in enumerate(w):
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[0, 1], [-wi ** 2, -0.04 * wi]]
        B[2 * i + 1] = Bm[i] * wi ** 2 / n_modes
    C = np.zeros((m, n))
    C[:, 0::2] = (Bm / 1.0).T
    return Plant(name=f"modal{n}", ss=StateSpace(A, B, C, np.zeros((m, m))))


def _chunk_args(ss, ctype_name, k_h, omega_h, sc, imp):
    """The arrays run_sweep receives (captured), for calling kernels directly."""
    got = {}
    orig = kb.run_sweep
    kb.run_sweep = lambda *a: got.setdefault("a", a)
    try:
        sweep(ss, ctype_name, k_h, omega_h, sc, imp, threads=1)
    finally:
        kb.run_sweep = orig
    return got["a"]


def _run_kernel(a, which):
    (Ad, Bd, C, bw, ctype, K, TOm, delay, limit, x0, seg, lev, band, sgn, ybound, T, *_o, lanes, _t) = a
    L = lanes
    tr = (lambda v: np.ascontiguousarray(v[:L].transpose(1, 2, 0)))
    Kc, Tc = np.ascontiguousarray(K[:L].T), np.ascontiguousarray(TOm[:L].T)
    p = C.shape[0]
    outs = [np.zeros((L, p)) for _ in range(4)] + [np.zeros(L, np.bool_), np.ones((L, p), np.bool_)]
    common = (Ad, Bd, C, bw, Kc, Tc, limit, x0, seg, tr(lev), tr(band), tr(sgn), ybound, T)
    if which == "loop":
        kb._chunk(Ad, Bd, C, bw, ctype, Kc, Tc, delay, *common[6:], *outs)
    elif which == "n4m2":
        kb._chunk_n4m2(*common, *outs)
    else:
        contract = not kb.CONTRACT if which.endswith("other_contraction") else kb.CONTRACT
        kind = {"blocked": "blocked", "unrolled": "unrolled"}.get(which.split("_")[0])   # else: by size
        f = cg.chunk_kernel(Ad.shape[0], Bd.shape[1], p, ctype, delay, L, contract, kind=kind)
        f(*common, cg.block_len(p, L), *outs)
    return outs


def test_generated_mems_kernel_bit_identical_to_hand_written(mems_plant, paper_controller):
    k_h = np.tile(paper_controller.k_h, (8, 1))
    omega_h = np.outer(np.geomspace(0.1, 10, 8), paper_controller.omega_h)
    a = _chunk_args(mems_plant.ss, "multi_higs", k_h, omega_h, Scenario(duration_s=0.05), Implementation(80000))
    for x, y in zip(_run_kernel(a, "gen"), _run_kernel(a, "n4m2")):
        assert np.array_equal(x, y)


CASES = [  # (modes, channels, controller type, delay, output limit)
    (1, 1, "higs", 2, None),
    (3, 2, "multi_higs", 0, (0.05, 0.05)),
    (2, 1, "cascade_higs", 1, None),
]


def _assert_sweep_matches_single_runs(plant, ctype, k_h, omega_h, sc, imp):
    """Second method: every run of the sweep against a single run of the engine (round-off)."""
    res = sweep(plant.ss, ctype, k_h, omega_h, sc, imp)
    T = 1 / imp.sample_rate_hz
    assert not res.diverged.any()
    for r in range(3):
        one = simulate(plant, Controller(ctype, tuple(k_h[r]), tuple(omega_h[r])), sc, implementation=imp)
        for i, mt in enumerate(one.metrics["closed_loop"]):
            assert res.iae[r, i] == pytest.approx(mt.iae, rel=1e-9)
            assert res.peak[r, i] == pytest.approx(mt.peak, rel=1e-12)
            if mt.settling_time_s is not None:
                assert abs(res.settling_time_s[r, i] - mt.settling_time_s) <= 1.01 * T


@pytest.mark.parametrize("modes,m,ctype,delay,limit", CASES)
def test_generated_kernels_match_loop_kernel_and_single_runs(modes, m, ctype, delay, limit):
    plant = _modal(modes, m, seed=modes + 10 * m)
    G0 = np.linalg.eigvalsh(-plant.ss.C @ np.linalg.solve(plant.ss.A, plant.ss.B)).max()
    c = 2 if ctype == "cascade_higs" else m
    k_h = np.full((3, c), 0.5 / G0 ** (1 / c))   # k G(0) < 1: the loop at rest is stable
    omega_h = np.outer([0.5, 1.0, 2.0], np.full(c, 300.0))
    imp = Implementation(20000, delay_samples=delay, output_limit=limit)
    sc = Scenario(kind="pulse", duration_s=0.1)
    a = _chunk_args(plant.ss, ctype, k_h, omega_h, sc, imp)
    gen, gen_x, loop = _run_kernel(a, "gen"), _run_kernel(a, "gen_other_contraction"), _run_kernel(a, "loop")
    for g, gx, lp in zip(gen[:4], gen_x[:4], loop[:4]):
        scale = np.abs(lp).max() + 1e-300
        assert np.abs(g - lp).max() <= 1e-9 * scale
        assert np.abs(gx - lp).max() <= 1e-9 * scale
    for g, gx, lp in zip(gen[4:], gen_x[4:], loop[4:]):
        assert np.array_equal(g, lp) and np.array_equal(gx, lp)
    _assert_sweep_matches_single_runs(plant, ctype, k_h, omega_h, sc, imp)


def test_generated_source_is_cached_by_shape(tmp_path, monkeypatch):
    monkeypatch.setenv("HIGS_KERNEL_CACHE", str(tmp_path))
    src = cg.source(2, 1, 1, 1, 0, True, 8)
    assert "fastmath={\"contract\"}" in src and cg.source(2, 1, 1, 1, 0, False, 8) != src
    assert cg.cache_dir() == tmp_path


BLOCKED_CASES = [  # (modes, channels, controller type, delay, output limit): 18, 24, 44 states
    (9, 1, "higs", 2, None),
    (9, 1, "cascade_higs", 1, None),
    (12, 2, "multi_higs", 0, (0.05, 0.05)),
    (22, 4, "multi_higs", 1, None),
]


def _stable_gains(plant, m, c, runs):
    G0 = np.linalg.eigvalsh(-plant.ss.C @ np.linalg.solve(plant.ss.A, plant.ss.B)).max()
    return np.full((runs, c), 0.5 / G0 ** (1 / c))   # k G(0) < 1: the loop at rest is stable


@pytest.mark.parametrize("modes,m,ctype,delay,limit", BLOCKED_CASES)
def test_blocked_kernels_bit_identical_to_loop_kernel_and_match_single_runs(modes, m, ctype, delay, limit):
    """The register-blocked kernel sums in the loop kernel's order: the same bits; and the sweep
    (which runs it for n > MAX_STATES, in 8-lane chunks) agrees with single runs to round-off."""
    plant = _modal(modes, m, seed=modes + 10 * m)
    assert plant.ss.n_states > cg.MAX_STATES and cg.kernel_kind(plant.ss.n_states) == "blocked"
    c = 2 if ctype == "cascade_higs" else m
    k_h = _stable_gains(plant, m, c, 3)
    omega_h = np.outer([0.5, 1.0, 2.0], np.full(c, 300.0))
    imp = Implementation(20000, delay_samples=delay, output_limit=limit)
    sc = Scenario(kind="pulse", duration_s=0.05)
    a = _chunk_args(plant.ss, ctype, k_h, omega_h, sc, imp)
    blk, loop = _run_kernel(a, "blocked"), _run_kernel(a, "loop")
    assert not loop[4].any()
    for b, lp in zip(blk, loop):
        assert np.array_equal(b, lp)
    _assert_sweep_matches_single_runs(plant, ctype, k_h, omega_h, sc, imp)


def test_blocked_kernel_matches_unrolled_kernel_with_row_and_column_tails():
    """6 states, 2 channels: one full 4-row tile plus 2 padded rows and columns; the unrolled
    kernel sums in another (balanced) order, and the blocked kernel with the other contraction
    setting rounds differently: round-off only, flags equal."""
    plant = _modal(3, 2, seed=32)
    k_h = _stable_gains(plant, 2, 2, 8)
    omega_h = np.outer(np.geomspace(0.3, 3, 8), [300.0, 300.0])
    a = _chunk_args(plant.ss, "multi_higs", k_h, omega_h, Scenario(kind="pulse", duration_s=0.05),
                    Implementation(20000))
    blk, unr, loop = _run_kernel(a, "blocked"), _run_kernel(a, "unrolled"), _run_kernel(a, "loop")
    blk_x = _run_kernel(a, "blocked_other_contraction")
    for b, bx, u, lp in zip(blk[:4], blk_x[:4], unr[:4], loop[:4]):
        assert np.array_equal(b, lp)
        assert np.abs(b - u).max() <= 1e-9 * (np.abs(u).max() + 1e-300)
        assert np.abs(bx - lp).max() <= 1e-9 * (np.abs(lp).max() + 1e-300)
    for b, bx, u in zip(blk[4:], blk_x[4:], unr[4:]):
        assert np.array_equal(b, u) and np.array_equal(bx, u)


def test_large_modal_sweep_runs_the_blocked_kernel_and_matches_the_loop_kernel():
    """The bundled 44-state 4x4 plant through ``sweep`` (32-lane chunks cut into 8-lane ones)
    against the loop kernel over the same 32 runs and against a single run."""
    import higs_cli

    plant = higs_cli.load_plant("large_modal_4x4")
    R = 128   # benchmarks/configs/large_modal_4x4_multi.yaml: k_h = 360 (k_h G(0) <= 0.5), 50 kHz
    k_h = np.full((R, 4), 360.0)
    omega_h = np.outer(np.geomspace(0.3, 3, R), np.full(4, 200.0))
    sc, imp = Scenario(kind="pulse", duration_s=0.01), Implementation(50000)
    res = sweep(plant.ss, "multi_higs", k_h, omega_h, sc, imp)
    a = _chunk_args(plant.ss, "multi_higs", k_h, omega_h, sc, imp)
    assert a[-2] == kb.LANES > kb.BLOCKED_LANES
    loop = _run_kernel(a, "loop")   # the first 32 runs
    assert not res.diverged.any() and not loop[4].any()
    for got, lp in zip((res.settling_time_s, res.overshoot_pct, res.iae, res.peak), loop[:4]):
        measured = ~np.isnan(got[:32])   # the sweep leaves NaN where no edge is measured
        assert measured.any() and np.array_equal(got[:32][measured], lp[measured])
    one = simulate(plant, Controller("multi_higs", tuple(k_h[5]), tuple(omega_h[5])), sc, implementation=imp)
    for i, mt in enumerate(one.metrics["closed_loop"]):
        assert res.iae[5, i] == pytest.approx(mt.iae, rel=1e-9)
        assert res.peak[5, i] == pytest.approx(mt.peak, rel=1e-12)
