"""Generated single-run kernels (higs_cli.sim.codegen_single) against the hand-written kernels.

The generated kernels repeat the operations of ``kernels.loop_n4m2`` (4-state 2x2 multi-HIGS, no
delay) and ``kernels.loop_generic`` (everything else) in the same order, so every array they
store must be bit-identical to the hand-written kernel's (compared as uint64 bit patterns, which
also tells -0.0 from 0.0), and so must the sample count, the projection count and the verdict.
A kernel that stores fewer arrays must leave the others untouched and store the same bits.
"""

from __future__ import annotations

import numpy as np
import pytest

from higs_cli.controller import Controller
from higs_cli.io.files import load_controller, load_plant
from higs_cli.plant import Implementation, StateSpace
from higs_cli.sim import codegen_single as cs
from higs_cli.sim import kernels
from higs_cli.sim.discrete import GENERATED_MIN_WORK, STORE_ALL, loop_arrays, loop_runner, simulate_discrete
from higs_cli.sim.scenarios import Scenario


def _bits(a):
    a = np.ascontiguousarray(a)
    return a.view(np.uint64) if a.dtype == np.float64 else a


def _hand(ss, ctrl, sc, imp):
    """The hand-written kernels, every array stored (the engine's kernel choice before codegen_single)."""
    Ad, Bd, t, w, x0, ctype, k_h, Tom, delay, limit, ybound = loop_arrays(ss, ctrl, sc, imp)
    N, n, m, p, nh = t.size, ss.n_states, ss.n_inputs, ss.n_outputs, k_h.size
    X, Y, U = np.empty((N, n)), np.empty((N, p)), np.empty((N, m))
    XH, E, M = np.empty((N, nh)), np.empty((N, nh)), np.empty((N, nh), np.int8)
    C, D = np.ascontiguousarray(ss.C, float), np.ascontiguousarray(ss.D, float)
    if ctype == 1 and (n, m, p) == (4, 2, 2) and delay == 0:
        r = kernels.loop_n4m2(Ad, Bd, C, w, k_h, Tom, limit, x0, ybound, X, Y, U, XH, M)
        E[:] = Y
    else:
        r = kernels.loop_generic(Ad, Bd, C, D, w, ctype, k_h, Tom, delay, limit, x0, ybound, X, Y, U, XH, E, M)
    s = slice(0, r[0])
    return r, {"x": X[s], "y": Y[s], "u": U[s], "x_h": XH[s], "e": E[s], "mode": M[s]}


def _generated(ss, ctrl, sc, imp, store=STORE_ALL):
    """The generated kernel (whatever the run's size), through the engine's runner."""
    run, bufs = loop_runner(ss, loop_arrays(ss, ctrl, sc, imp), store, generated=True)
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
    siso = _siso_mode()
    c_siso = Controller("higs", (0.5,), (2 * np.pi * 300.0,))    # k_h G(0) = 0.5
    c_chain3 = Controller("multi_higs", (175.0, 175.0), (20.0, 20.0))
    c_casc = Controller("cascade_higs", (100.0, 5.0), (30.0, 30.0))
    pulse = Scenario(kind="pulse", duration_s=0.2)
    return {
        "mems_d0": (mems.ss, paper, pulse, Implementation(80000.0)),
        "mems_d0_limit": (mems.ss, paper, pulse, Implementation(80000.0, output_limit=(0.05,))),
        "mems_d1_limit": (mems.ss, paper, pulse, Implementation(80000.0, delay_samples=1, output_limit=(0.05,))),
        "mems_open": (mems.ss, None, pulse, Implementation(80000.0)),
        "siso_d0": (siso, c_siso, Scenario(duration_s=0.05, frequency_hz=100.0), Implementation(20000.0)),
        "siso_d2_limit": (siso, c_siso, Scenario(duration_s=0.05, frequency_hz=100.0),
                          Implementation(20000.0, delay_samples=2, output_limit=(0.05,))),
        "chain3_d0": (chain3.ss, c_chain3, Scenario(kind="pulse", duration_s=2.0), Implementation(10000.0)),
        "chain3_d1": (chain3.ss, c_chain3, Scenario(kind="pulse", duration_s=2.0), Implementation(10000.0, delay_samples=1)),
        "mems_initial": (mems.ss, paper, Scenario(kind="initial", duration_s=0.05, x0=(1e-3, -2e-3, 0.5, 0.3)),
                         Implementation(80000.0)),
        "cascade_d0": (chain2.ss, c_casc, Scenario(duration_s=2.0), Implementation(1000.0)),
        "cascade_d2_limit": (chain2.ss, c_casc, Scenario(duration_s=2.0),
                             Implementation(1000.0, delay_samples=2, output_limit=(0.002,))),
    }


CASES = _cases()


@pytest.mark.parametrize("case", list(CASES))
def test_generated_kernel_bit_identical_to_hand_written(case):
    ss, ctrl, sc, imp = CASES[case]
    r_hand, ref = _hand(ss, ctrl, sc, imp)
    r_gen, got = _generated(ss, ctrl, sc, imp)
    assert r_gen == r_hand
    for name in STORE_ALL:
        if ctrl is None and name in ("x_h", "e", "mode"):
            assert name not in got          # an open loop has no HIGS
            continue
        assert got[name].shape == ref[name].shape, name
        np.testing.assert_array_equal(_bits(got[name]), _bits(ref[name]), err_msg=name)
    if ctrl is not None:   # the run exercises both modes (else the projection code went untested)
        assert np.any(ref["mode"] == 1) and np.any(ref["mode"] == 0)
        if imp.output_limit is not None:   # and the limit binds
            assert np.max(np.abs(ref["x_h"])) > imp.output_limit[0]


def test_engine_runs_the_generated_kernel_on_a_long_run():
    # 1 s of MEMS at 80 kHz is past GENERATED_MIN_WORK: simulate_discrete picks the generated kernel
    ss, ctrl, _, imp = CASES["mems_d0"]
    sc = Scenario(kind="pulse", duration_s=1.0)
    assert 80001 * 4 * (4 + 2) >= GENERATED_MIN_WORK
    (steps, events, diverged), ref = _hand(ss, ctrl, sc, imp)
    tr = simulate_discrete(ss, ctrl, sc, imp)
    assert (tr.t.size, tr.events, tr.diverged) == (steps, events, diverged)
    for name in STORE_ALL:
        np.testing.assert_array_equal(_bits(getattr(tr, name)), _bits(ref[name]), err_msg=name)
    assert tr.e is not tr.y


# each (case, store) pair compiles a kernel of its own: a few seconds each on a cold cache
@pytest.mark.parametrize("case, store", [("mems_d0", ("y",)), ("mems_d0", ("y", "u")), ("mems_d1_limit", ("x", "e")),
                                         ("chain3_d1", ("u", "e", "mode")), ("cascade_d2_limit", ("e",)),
                                         ("cascade_d2_limit", ("x_h", "mode")), ("mems_open", ("y",)), ("siso_d0", ())])
def test_stored_subset_same_bits_others_none(case, store):
    ss, ctrl, sc, imp = CASES[case]
    r_hand, ref = _hand(ss, ctrl, sc, imp)
    r_gen, got = _generated(ss, ctrl, sc, imp, store)
    assert r_gen == r_hand and set(got) == set(store) - ({"x_h", "e", "mode"} if ctrl is None else set())
    for name in got:
        np.testing.assert_array_equal(_bits(got[name]), _bits(ref[name]), err_msg=name)
    # the engine's result (a short run: the hand-written kernel) has exactly the arrays asked for
    steps, events, diverged = r_hand
    tr = simulate_discrete(ss, ctrl, sc, imp, store=store)
    assert (tr.t.size, tr.events, tr.diverged) == (steps, events, diverged)
    for name in STORE_ALL:
        got = getattr(tr, name)
        if ctrl is None and name in ("x_h", "e"):
            assert got.shape == (steps, 0)      # an open loop has no HIGS
        elif name in store and not (ctrl is None and name == "mode"):
            np.testing.assert_array_equal(_bits(got), _bits(ref[name]), err_msg=name)
        else:
            assert got is None, name


def test_divergence_cut_at_the_same_sample():
    # positive feedback with k_h G(0) = 50, far beyond the sector bound 1: the loop runs away
    ss = _siso_mode()
    ctrl = Controller("higs", (50.0,), (2 * np.pi * 3000.0,))
    sc, imp = Scenario(kind="step", duration_s=0.5), Implementation(20000.0)
    (steps, events, diverged), ref = _hand(ss, ctrl, sc, imp)
    assert diverged and steps < 10001
    for store in (STORE_ALL, ("y",)):
        r, got = _generated(ss, ctrl, sc, imp, store)
        assert r == (steps, events, True)
        np.testing.assert_array_equal(_bits(got["y"]), _bits(ref["y"]))


def test_open_loop_feedthrough():
    # D != 0 in the open loop: y_k = C x_k + D w_k, summed in loop_generic's order
    ss = StateSpace(np.array([[-50.0, 1.0], [0.0, -80.0]]), np.array([[1.0, 0.0], [0.5, 1.0]]),
                    np.array([[1.0, -2.0], [0.3, 0.7]]), np.array([[0.1, 0.0], [-0.2, 0.05]]))
    sc, imp = Scenario(kind="pulse", duration_s=0.3), Implementation(1000.0)
    (steps, _, _), ref = _hand(ss, None, sc, imp)
    _, got = _generated(ss, None, sc, imp)
    for name in ("x", "y", "u"):
        np.testing.assert_array_equal(_bits(got[name]), _bits(ref[name]), err_msg=name)
    # and against the definition y = C x + D w, to round-off
    w = loop_arrays(ss, None, sc, imp)[3]
    np.testing.assert_allclose(got["y"], got["x"] @ ss.C.T + w @ ss.D.T, rtol=0, atol=1e-14 * np.max(np.abs(got["y"])))


def test_unknown_store_name_is_refused():
    from higs_cli.errors import ArgumentError

    ss, ctrl, sc, imp = CASES["siso_d0"]
    with pytest.raises(ArgumentError, match="store"):
        simulate_discrete(ss, ctrl, sc, imp, store=("y", "trajectory"))


def test_kernel_constants_match_the_hand_written_module():
    assert cs.FLUSH_EVERY == kernels.FLUSH_EVERY
    assert cs.MAX_STATES >= 6     # the 3-mode 2x2 plant above runs a generated kernel
    src = cs.source(4, 2, 2, 1, 0, True, False, ("y",))
    assert "X[" not in src and "U[" not in src and "XH[" not in src and "Y[k, 0]" in src
    assert "min(max(" not in src   # no saturation when every limit is infinite
    assert "%" not in src          # no modulo test in the sample loop
