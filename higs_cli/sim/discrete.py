"""Discrete-time engine: the HIGS loop as an 80 kHz controller runs it.

Model, sample period ``T = 1/sample_rate_hz``, samples ``t_k = k T`` up to the duration:

- plant: exact zero-order-hold discretization ``x_{k+1} = Ad x_k + Bd u_k``, ``y_k = C x_k``;
- input: ``u_k = sat(HIGS output at sample k - d) + w(t_k)`` (``d = delay_samples``; before the
  first computed output the controller outputs 0). ``sat`` clips each channel of the
  *controller output* to ``+-output_limit`` (actuator limit); the disturbance adds after it.
  The HIGS state itself is not clipped (the sector already bounds it);
- HIGS, integrate then project (docs/theory.md §6):
  ``xh_{k+1} = clip(xh_k + T omega_h e_k, between 0 and k_h e_{k+1})``, ``e = y`` (positive
  feedback, sign conventions in :mod:`higs_cli.sim.scenarios`). The sector holds exactly at
  every sample; cascade: ``e2 = x1``, ``u = x2``, each stage integrates then projects.

A closed loop with feedthrough (``D != 0``) is rejected: ``e_{k+1}`` would depend on
``u_{k+1}`` through the projection (an algebraic loop). Open loop handles any ``D``.
"""

from __future__ import annotations

import numpy as np

from higs_cli.controller import Controller
from higs_cli.errors import ArgumentError
from higs_cli.plant import Implementation, StateSpace
from higs_cli.sim.sampled import (  # noqa: F401 - re-exported names of the discrete engine
    ACCELERATE_MAX_STATES,
    CTYPE,
    SampledLoop,
    accelerated,
    divergence_bound,
    output_limits,
    sample_times,
    sampled_loop,
)
from higs_cli.sim.scenarios import Scenario
from higs_cli.sim.trajectory import Trajectory

STORE_ALL = ("x", "y", "u", "x_h", "e", "mode")   # the arrays of a Trajectory a run can store


def loop_runner(loop: SampledLoop, store=STORE_ALL, accelerate: bool | None = None):
    """A closure running ``loop`` into preallocated buffers, and the buffers.

    ``store`` names the arrays the caller needs (a subset of :data:`STORE_ALL`); only those are
    allocated and written (a multi-HIGS's ``e`` is its output ``y``: one buffer). ``accelerate``:
    None applies the rule of :func:`higs_cli.sim.sampled.accelerated`; True/False force the back
    end (tests, ``higs bench``; the same bits either way).
    ``run()`` returns (samples, projections, diverged).
    """
    bad = set(store) - set(STORE_ALL)
    if bad:
        raise ArgumentError("store", f"expected names among {', '.join(STORE_ALL)}, got {', '.join(sorted(bad))}")
    n, m, p, nh = loop.shape
    N, ctype = loop.samples, loop.ctype
    asked = set(store) if nh else set(store) - {"x_h", "e", "mode"}
    want = {"x": "x" in asked, "y": "y" in asked or ("e" in asked and ctype == 1), "u": "u" in asked,
            "h": bool(asked & {"x_h", "mode"}), "e": "e" in asked and ctype == 2}
    none = np.empty((0, 0))
    X = np.empty((N, n)) if want["x"] else none
    Y = np.empty((N, p)) if want["y"] else none
    U = np.empty((N, m)) if want["u"] else none
    XH = np.empty((N, nh)) if want["h"] else none
    E = np.empty((N, nh)) if want["e"] else none
    M = np.empty((N, nh), np.int8) if want["h"] else np.empty((0, 0), np.int8)
    if (accelerated(loop) if accelerate is None else accelerate) and n <= ACCELERATE_MAX_STATES:
        from higs_cli.sim import codegen_single as cs

        sat = ctype != 0 and bool(np.any(np.isfinite(loop.limit)))
        fn = cs.single_kernel(n, m, p, ctype, loop.delay, sat, tuple(k for k, v in want.items() if v))
    else:
        from higs_cli.sim import kernels

        fn = kernels.loop_generic

    def run():
        return fn(loop.Ad, loop.Bd, loop.C, loop.D, loop.w, ctype, loop.k_h, loop.t_omega_h, loop.delay,
                  loop.limit, loop.x0, loop.ybound, X, Y, U, XH, E, M)

    bufs = {"x": X, "y": Y, "u": U, "x_h": XH, "mode": M, "e": Y if ctype == 1 else E}
    return run, {k: v for k, v in bufs.items() if k in asked}


def simulate_discrete(ss: StateSpace, controller: Controller | None, scenario: Scenario,
                      implementation: Implementation, *, source: str = "plant",
                      store=STORE_ALL, inputs=None) -> Trajectory:
    """Simulate the sampled loop (``controller=None``: open loop, ``u = w``).

    Returns a :class:`Trajectory` with one row per sample; on divergence it is cut at the
    first sample whose output exceeds the divergence bound and ``diverged`` is True.
    ``store`` names the arrays the caller needs (a subset of :data:`STORE_ALL`); the others are
    ``None`` in the result (``t`` and ``w`` are always there; the kernels do not even write them).
    A multi-HIGS's ``e`` is the very array ``y`` (its input is the plant output).
    An open loop has no HIGS: its ``x_h`` and ``e`` have zero columns and ``mode`` is ``None``.
    ``inputs``: the ``t`` and ``w`` of an earlier run of the same scenario and rate, shared.
    """
    loop = sampled_loop(ss, controller, scenario, implementation, source, inputs)
    nh = loop.k_h.size
    run, bufs = loop_runner(loop, store)
    steps, events, diverged = run()
    s = slice(0, steps)

    def part(name):
        if not nh and name in ("x_h", "e"):
            return np.empty((steps, 0))
        return bufs[name][s] if name in bufs else None

    return Trajectory(t=loop.t[s], x=part("x"), y=part("y"), u=part("u"), w=loop.w[s], x_h=part("x_h"),
                      e=part("e"), mode=part("mode") if nh else None, engine="discrete",
                      diverged=bool(diverged), events=int(events))
