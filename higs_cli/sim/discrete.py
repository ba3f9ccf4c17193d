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
from higs_cli.errors import ArgumentError, InputError
from higs_cli.lti import dc_gain, zoh
from higs_cli.plant import Implementation, StateSpace
from higs_cli.sim.scenarios import Scenario
from higs_cli.sim.trajectory import Trajectory

CTYPE = {None: 0, "higs": 1, "multi_higs": 1, "cascade_higs": 2}


def sample_times(scenario: Scenario, sample_rate_hz: float) -> np.ndarray:
    """Sample instants ``k T`` in ``[0, duration]``."""
    T = 1.0 / sample_rate_hz
    N = int(np.floor(scenario.duration_s * sample_rate_hz * (1 + 1e-12))) + 1
    return np.arange(N) * T


def output_limits(implementation: Implementation, m: int, src: str = "implementation") -> np.ndarray:
    """Per-channel controller output limit (inf where none)."""
    lim = implementation.output_limit
    if lim is None:
        return np.full(m, np.inf)
    if len(lim) == 1:
        return np.full(m, float(lim[0]))
    if len(lim) != m:
        raise InputError(src, "implementation.output_limit", f"expected 1 or {m} values (one per channel), got {len(lim)}")
    return np.asarray(lim, float)


def divergence_bound(ss: StateSpace, w: np.ndarray, x0: np.ndarray) -> float:
    """|y| beyond which a run counts as diverged: 1e8 times the expected output scale."""
    wmax = float(np.max(np.abs(w), initial=0.0))
    try:
        g = float(np.max(np.abs(dc_gain(ss)), initial=0.0)) * ss.n_inputs
    except np.linalg.LinAlgError:
        g = float(np.linalg.norm(ss.C, 2) * np.linalg.norm(ss.B, 2) + np.linalg.norm(ss.D, 2))
    scale = max(g * wmax, float(np.linalg.norm(ss.C, 2) * np.linalg.norm(x0)), float(np.linalg.norm(ss.D, 2)) * wmax)
    return 1e300 if scale == 0.0 or not np.isfinite(scale) else 1e8 * scale


def loop_arrays(ss: StateSpace, controller: Controller | None, scenario: Scenario,
                implementation: Implementation, source: str = "plant"):
    """Everything the kernels need, validated: (Ad, Bd, t, w, x0, ctype, k_h, Tom, delay, limit, ybound)."""
    fs = implementation.sample_rate_hz
    if fs is None or not fs > 0:
        raise InputError("implementation", "sample_rate_hz", "needed by the discrete engine (a positive number, Hz)")
    n, m, p = ss.n_states, ss.n_inputs, ss.n_outputs
    T = 1.0 / fs
    Ad, Bd = zoh(ss, T)
    t = sample_times(scenario, fs)
    w = np.ascontiguousarray(scenario.input_at(t, m), dtype=float)
    x0 = np.zeros(n)
    if scenario.x0 is not None:
        if len(scenario.x0) != n:
            raise ArgumentError("scenario.x0", f"expected {n} numbers (one per plant state), got {len(scenario.x0)}")
        x0 = np.asarray(scenario.x0, float)
    ctype = CTYPE[None if controller is None else controller.type]
    if controller is None:
        k_h = np.zeros(0)
        Tom = np.zeros(0)
    else:
        if np.any(ss.D != 0):
            raise InputError(source, "state_space.D", "the discrete HIGS loop needs D = 0 (a feedthrough makes "
                             "e_{k+1} depend on u_{k+1} through the projection: an algebraic loop)")
        need = (p if ctype == 1 else 1)
        if p != m or (ctype == 1 and len(controller.k_h) != p) or (ctype == 2 and p != 1):
            raise InputError("controller", "controller.k_h", f"does not fit a plant with {p} outputs x {m} inputs")
        k_h = np.asarray(controller.k_h, float)
        Tom = T * np.asarray(controller.omega_h, float)
        assert k_h.size == (need if ctype == 1 else 2)
    delay = int(implementation.delay_samples or 0)
    limit = output_limits(implementation, m)
    ybound = divergence_bound(ss, w, x0)
    return Ad, Bd, t, w, x0, ctype, k_h, Tom, delay, limit, ybound


STORE_ALL = ("x", "y", "u", "x_h", "e", "mode")   # the arrays of a Trajectory a run can store
# A run with fewer multiply-adds than this (samples x n (n + m)) runs the precompiled hand-written
# kernels: compiling a generated variant (seconds, once per machine and shape) would cost more
# than it saves. Both give the same bits, so the choice changes only the speed.
GENERATED_MIN_WORK = 1_000_000


def loop_runner(ss: StateSpace, arrays, store=STORE_ALL, generated: bool | None = None):
    """A closure running the loop into preallocated buffers, and the buffers.

    ``arrays`` is what :func:`loop_arrays` returns; ``store`` names the arrays the caller needs
    (a subset of :data:`STORE_ALL`). Plants of up to ``codegen_single.MAX_STATES`` states run a
    kernel generated for their shape that writes only those (``generated=None``: when the run
    has at least :data:`GENERATED_MIN_WORK` multiply-adds); other runs
    :func:`higs_cli.sim.kernels.loop_n4m2` or :func:`~higs_cli.sim.kernels.loop_generic`, which write
    everything. ``run()`` returns (samples, projections, diverged); the buffers are a dict of the
    stored arrays (one row per sample).
    """
    from higs_cli.sim import codegen_single as cs
    from higs_cli.sim import kernels

    bad = set(store) - set(STORE_ALL)
    if bad:
        raise ArgumentError("store", f"expected names among {', '.join(STORE_ALL)}, got {', '.join(sorted(bad))}")
    Ad, Bd, t, w, x0, ctype, k_h, Tom, delay, limit, ybound = arrays
    N, n, m, p, nh = t.size, ss.n_states, ss.n_inputs, ss.n_outputs, k_h.size
    C = np.ascontiguousarray(ss.C, float)
    D = np.ascontiguousarray(ss.D, float)
    asked = set(store) if nh else set(store) - {"x_h", "e", "mode"}
    want = set(asked)
    if generated is None:
        generated = N * n * (n + m) >= GENERATED_MIN_WORK
    hand = n > cs.MAX_STATES or not generated
    if hand:
        want |= {"x", "y", "u", "x_h", "e", "mode"} if nh else {"x", "y", "u"}
    kern = {"x": "x" in want, "y": "y" in want or ("e" in want and ctype == 1), "u": "u" in want,
            "h": bool(want & {"x_h", "mode"}), "e": "e" in want and ctype == 2}
    none = np.empty((0, 0))
    X = np.empty((N, n)) if kern["x"] else none
    Y = np.empty((N, p)) if kern["y"] else none
    U = np.empty((N, m)) if kern["u"] else none
    XH = np.empty((N, nh)) if kern["h"] else none
    E = np.empty((N, nh)) if kern["e"] or hand else none
    M = np.empty((N, nh), np.int8) if kern["h"] else np.empty((0, 0), np.int8)
    if hand and ctype == 1 and (n, m, p) == (4, 2, 2) and delay == 0:
        def run():
            out = kernels.loop_n4m2(Ad, Bd, C, w, k_h, Tom, limit, x0, ybound, X, Y, U, XH, M)
            E[:] = Y
            return out
    elif hand:
        def run():
            return kernels.loop_generic(Ad, Bd, C, D, w, ctype, k_h, Tom, delay, limit, x0, ybound,
                                        X, Y, U, XH, E, M)
    else:
        pairwise = ctype == 1 and (n, m, p) == (4, 2, 2) and delay == 0   # loop_n4m2's sums
        sat = ctype != 0 and bool(np.any(np.isfinite(limit)))
        fn = cs.single_kernel(n, m, p, ctype, delay, pairwise, sat, tuple(k for k, v in kern.items() if v))

        def run():
            return fn(Ad, Bd, C, D, w, k_h, Tom, limit, x0, ybound, X, Y, U, XH, E, M)
    bufs = {"x": X, "y": Y, "u": U, "x_h": XH, "mode": M}
    if "e" in want and ctype == 1 and not hand:
        bufs["e"] = Y          # a multi-HIGS's input is the plant output (copied when returned)
    elif "e" in want:
        bufs["e"] = E
    return run, {k: v for k, v in bufs.items() if k in asked}


def simulate_discrete(ss: StateSpace, controller: Controller | None, scenario: Scenario,
                      implementation: Implementation, *, source: str = "plant",
                      store=STORE_ALL) -> Trajectory:
    """Simulate the sampled loop (``controller=None``: open loop, ``u = w``).

    Returns a :class:`Trajectory` with one row per sample; on divergence it is cut at the
    first sample whose output exceeds the divergence bound and ``diverged`` is True.
    ``store`` names the arrays the caller needs (a subset of :data:`STORE_ALL`); the others are
    ``None`` in the result (``t`` and ``w`` are always there; a generated kernel, see
    :func:`loop_runner`, does not even write them).
    An open loop has no HIGS: its ``x_h`` and ``e`` have zero columns and ``mode`` is ``None``.
    """
    arrays = loop_arrays(ss, controller, scenario, implementation, source)
    t, w, k_h = arrays[2], arrays[3], arrays[6]
    nh = k_h.size
    run, bufs = loop_runner(ss, arrays, store)
    steps, events, diverged = run()
    s = slice(0, steps)
    if "e" in bufs and bufs["e"] is bufs.get("y"):
        bufs["e"] = bufs["e"].copy()

    def part(name):
        if not nh and name in ("x_h", "e"):
            return np.empty((steps, 0))
        return bufs[name][s] if name in bufs else None

    return Trajectory(t=t[s], x=part("x"), y=part("y"), u=part("u"), w=w[s], x_h=part("x_h"), e=part("e"),
                      mode=part("mode") if nh else None, engine="discrete", diverged=bool(diverged),
                      events=int(events))
