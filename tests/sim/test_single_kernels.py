"""Single-run back ends: the generic kernel against a plain-Python oracle of the documented loop, and
the generated accelerator against the generic kernel, bit for bit.

The oracle below is written from the equations of docs/kernels.md in plain Python floats (IEEE
double, one rounding per operation, sums from 0.0 left to right), independently of numba: the generic
kernel must give its bits exactly. The accelerator (higs_cli.sim.codegen_single) repeats the generic
kernel's operations, so every array it stores must be bit-identical too (compared as uint64 bit
patterns, which also tells -0.0 from 0.0), and so must the sample count, the projection count
and the verdict. Each accelerator variant compiles once (a few seconds): the cases are few and
chosen to cover the controller types, delays, limits and the open loop with feedthrough.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from higs_cli.controller import Controller
from higs_cli.io.files import load_controller, load_plant
from higs_cli.plant import Implementation, StateSpace
from higs_cli.sim.discrete import STORE_ALL, loop_runner, simulate_discrete
from higs_cli.sim.sampled import sampled_loop
from higs_cli.sim.scenarios import Scenario


def _bits(a):
    a = np.ascontiguousarray(a)
    return a.view(np.uint64) if a.dtype == np.float64 else a


def _sum(terms, s=0.0):
    """s + t0 + t1 + ..., left to right (floats), as the kernels sum: from 0.0."""
    for t in terms:
        s = s + t
    return s


def oracle(loop, samples):
    """The documented loop in plain Python: (y, u, x_h, mode) per sample, events, diverged."""
    n, m, p, c = loop.shape
    A, B, C, D = (a.tolist() for a in (loop.Ad, loop.Bd, loop.C, loop.D))
    w = loop.w.tolist()
    x = [float(v) for v in loop.x0]
    xh, mode = [0.0] * c, [0] * c
    ring = [[0.0] * m for _ in range(loop.delay + 1)]
    tiny = 1e-290 * loop.ybound if loop.ybound < 1e200 else 0.0

    def out(x, k):
        return [_sum([C[i][j] * x[j] for j in range(n)] + ([] if loop.ctype else [D[i][j] * w[k][j] for j in range(m)]))
                for i in range(p)]

    def proj(h, tom, e_prev, b):          # integrate, then project (docs/kernels.md)
        cand = h + tom * e_prev
        lo, hi = (b if b < 0.0 else 0.0), (b if b > 0.0 else 0.0)
        v = hi if cand > hi else (lo if cand < lo else cand)
        return v, int(v != cand and v != 0.0)

    def sat(v, lim):
        t = -lim if -lim > v else v
        return lim if lim < t else t

    y = out(x, 0)
    rows, events = [], 0
    for k in range(samples):
        if k % 32 == 0:
            x = [0.0 if abs(v) < tiny else v for v in x]
            xh = [0.0 if abs(v) < tiny else v for v in xh]
        slot = k % (loop.delay + 1)
        if loop.ctype == 1:
            ring[slot] = [sat(xh[i], loop.limit[i]) for i in range(m)]
        elif loop.ctype == 2:
            ring[slot] = [sat(xh[1], loop.limit[0])]
        rd = (k + 1) % (loop.delay + 1)
        u = [w[k][i] + (ring[rd][i] if loop.ctype else 0.0) for i in range(m)]
        rows.append((list(y), u, list(xh), list(mode)))
        x = [_sum([A[i][j] * x[j] for j in range(n)] + [B[i][j] * u[j] for j in range(m)]) for i in range(n)]
        yn = out(x, k + 1) if (loop.ctype or k + 1 < loop.samples) else [_sum([C[i][j] * x[j] for j in range(n)]) for i in range(p)]
        if not all(abs(v) <= loop.ybound for v in yn):
            return rows, events, True
        if loop.ctype == 1:
            for i in range(c):
                xh[i], mode[i] = proj(xh[i], loop.t_omega_h[i], y[i], loop.k_h[i] * yn[i])
        elif loop.ctype == 2:
            v1, g1 = proj(xh[0], loop.t_omega_h[0], y[0], loop.k_h[0] * yn[0])
            v2, g2 = proj(xh[1], loop.t_omega_h[1], xh[0], loop.k_h[1] * v1)
            xh, mode = [v1, v2], [g1, g2]
        events += sum(mode)
        y = yn
    return rows, events, False


def _run(loop, accelerate, store=STORE_ALL):
    run, bufs = loop_runner(loop, store, accelerate=accelerate)
    r = run()
    return r, {k: v[:r[0]] for k, v in bufs.items()}


WN = 2 * np.pi * 300.0


def _siso_mode(zeta=0.02, wn=WN):
    """One collocated mode, force in, displacement out, unit DC gain: y = wn^2 / (s^2 + 2 zeta wn s + wn^2) u."""
    A = np.array([[0.0, 1.0], [-wn ** 2, -2 * zeta * wn]])
    return StateSpace(A, np.array([[0.0], [wn ** 2]]), np.array([[1.0, 0.0]]), np.zeros((1, 1)))


def _cases():
    mems, paper = load_plant("mems_2dof"), load_controller("mems_2dof_paper")
    chain3 = load_plant("chain3_mimo_2x2")
    chain2 = load_plant("chain2_collocated")
    c_siso = Controller("higs", (0.5,), (2 * np.pi * 300.0,))    # k_h G(0) = 0.5
    c_chain3 = Controller("multi_higs", (175.0, 175.0), (20.0, 20.0))
    c_casc = Controller("cascade_higs", (100.0, 5.0), (30.0, 30.0))
    pulse = Scenario(kind="pulse", duration_s=0.2)
    feed = StateSpace(np.array([[-50.0, 1.0], [0.0, -80.0]]), np.array([[1.0, 0.0], [0.5, 1.0]]),
                      np.array([[1.0, -2.0], [0.3, 0.7]]), np.array([[0.1, 0.0], [-0.2, 0.05]]))
    return {
        "mems_d0": (mems.ss, paper, pulse, Implementation(80000.0)),
        "mems_d1_limit": (mems.ss, paper, pulse, Implementation(80000.0, delay_samples=1, output_limit=(0.05,))),
        "siso_d2_limit": (_siso_mode(), c_siso, Scenario(duration_s=0.05, frequency_hz=100.0),
                          Implementation(20000.0, delay_samples=2, output_limit=(0.05,))),
        "chain3_d1": (chain3.ss, c_chain3, Scenario(kind="pulse", duration_s=2.0), Implementation(10000.0, delay_samples=1)),
        "mems_initial": (mems.ss, paper, Scenario(kind="initial", duration_s=0.05, x0=(1e-3, -2e-3, 0.5, 0.3)),
                         Implementation(80000.0)),
        "cascade_d2_limit": (chain2.ss, c_casc, Scenario(duration_s=2.0),
                             Implementation(1000.0, delay_samples=2, output_limit=(0.002,))),
        "open_feedthrough": (feed, None, Scenario(kind="pulse", duration_s=0.3), Implementation(1000.0)),
    }


CASES = _cases()


@pytest.mark.parametrize("case", list(CASES))
def test_generic_kernel_is_the_documented_loop_bit_for_bit(case):
    ss, ctrl, sc, imp = CASES[case]
    loop = sampled_loop(ss, ctrl, sc, imp)
    N = min(loop.samples, 3000)    # the oracle is plain Python
    (steps, events, diverged), got = _run(loop, False)
    rows, ev, div = oracle(loop, N)
    assert not div and len(rows) == N
    for k in (0, 1, 2, N // 3, N - 1):
        y, u, xh, mode = rows[k]
        np.testing.assert_array_equal(_bits(got["y"][k]), _bits(np.array(y)))
        np.testing.assert_array_equal(_bits(got["u"][k]), _bits(np.array(u)))
        if ctrl is not None:
            np.testing.assert_array_equal(_bits(got["x_h"][k]), _bits(np.array(xh)))
            np.testing.assert_array_equal(got["mode"][k], mode)
    if N == loop.samples:
        assert events == ev
    if ctrl is not None:   # the run exercises both modes (else the projection went untested)
        assert np.any(got["mode"] == 1) and np.any(got["mode"] == 0)
        if imp.output_limit is not None:   # and the limit binds
            assert np.max(np.abs(got["x_h"])) > imp.output_limit[0]


@pytest.mark.parametrize("case", ["mems_d0", "mems_d1_limit", "cascade_d2_limit", "open_feedthrough"])
def test_accelerator_bit_identical_to_generic_kernel(case):
    ss, ctrl, sc, imp = CASES[case]
    loop = sampled_loop(ss, ctrl, sc, imp)
    r_gen, ref = _run(loop, False)
    r_acc, got = _run(loop, True)
    assert r_acc == r_gen
    assert set(got) == set(ref)
    for name in got:
        np.testing.assert_array_equal(_bits(got[name]), _bits(ref[name]), err_msg=name)


# each (case, store) pair compiles an accelerator of its own
@pytest.mark.parametrize("case, store", [("mems_d1_limit", ("x", "e")), ("cascade_d2_limit", ("e", "mode"))])
def test_stored_subset_same_bits_others_none(case, store):
    ss, ctrl, sc, imp = CASES[case]
    loop = sampled_loop(ss, ctrl, sc, imp)
    r_gen, ref = _run(loop, False)
    for accelerate in (False, True):
        r, got = _run(loop, accelerate, store)
        assert r == r_gen and set(got) == set(store)
        for name in got:
            np.testing.assert_array_equal(_bits(got[name]), _bits(ref[name]), err_msg=name)
    tr = simulate_discrete(ss, ctrl, sc, imp, store=store)
    assert (tr.t.size, tr.events, tr.diverged) == r_gen
    for name in STORE_ALL:
        got = getattr(tr, name)
        if name in store:
            np.testing.assert_array_equal(_bits(got), _bits(ref[name]), err_msg=name)
        else:
            assert got is None, name


def test_multi_higs_input_is_the_output_array():
    # e = y for one HIGS per channel: one buffer, not a copy (the memory of a stored run)
    ss, ctrl, sc, imp = CASES["mems_d0"]
    tr = simulate_discrete(ss, ctrl, sc, imp)
    assert np.shares_memory(tr.e, tr.y) and np.array_equal(tr.e, tr.y)


def test_divergence_cut_at_the_same_sample():
    # positive feedback with k_h G(0) = 50, far beyond the sector bound 1: the loop runs away
    ss = _siso_mode()
    ctrl = Controller("higs", (50.0,), (2 * np.pi * 3000.0,))
    loop = sampled_loop(ss, ctrl, Scenario(kind="step", duration_s=0.5), Implementation(20000.0))
    rows, events, diverged = oracle(loop, loop.samples)
    assert diverged and len(rows) < loop.samples
    for accelerate in (False, True):
        r, got = _run(loop, accelerate, ("y",))
        assert r == (len(rows), events, True)
        np.testing.assert_array_equal(_bits(got["y"]), _bits(np.array([row[0] for row in rows])))


def test_open_loop_feedthrough_against_the_definition():
    # D != 0 in the open loop: y_k = C x_k + D w_k, to round-off
    ss, _, sc, imp = CASES["open_feedthrough"]
    loop = sampled_loop(ss, None, sc, imp)
    _, got = _run(loop, False)
    atol = 1e-14 * np.max(np.abs(got["y"]))
    np.testing.assert_allclose(got["y"], got["x"] @ ss.C.T + loop.w @ ss.D.T, rtol=0, atol=atol)
    assert math.isfinite(atol) and atol > 0


def test_unknown_store_name_is_refused():
    from higs_cli.errors import ArgumentError

    ss, ctrl, sc, imp = CASES["siso_d2_limit"]
    with pytest.raises(ArgumentError, match="store"):
        simulate_discrete(ss, ctrl, sc, imp, store=("y", "trajectory"))


def test_accelerator_source_leaves_out_what_is_not_needed():
    from higs_cli.sim import codegen_single as cs

    src = cs.source(4, 2, 2, 1, 0, False, ("y",))
    assert "X[" not in src and "U[" not in src and "XH[" not in src and "Y[k, 0]" in src
    assert "saturate(" not in src  # no saturation: every limit infinite
    assert "%" not in src          # no modulo test in the sample loop
    assert "integrate_project(" in src and "cand" not in src   # the step is imported, not rewritten


def test_simulate_holds_at_most_16_doubles_per_sample_for_mems(mems_plant, paper_controller):
    """What a MEMS simulation keeps: both loops' y and u, x_h, e (the array y), mode, one t and w."""
    from higs_cli.sim import simulate

    res = simulate(mems_plant, paper_controller, Scenario(kind="pulse", duration_s=0.05))
    bases = {}
    for tr in (res.open_loop, res.closed_loop):
        for name in ("t", "x", "y", "u", "w", "x_h", "e", "mode"):
            a = getattr(tr, name)
            while a is not None and a.base is not None:
                a = a.base
            if a is not None:
                bases[id(a)] = a.nbytes
    per_sample = sum(bases.values()) / 8 / res.closed_loop.t.size
    assert 10 <= per_sample <= 16, per_sample
