"""The sampled HIGS loop as every back end takes it: one record, its constants computed in one place.

:func:`sampled_loop` builds a :class:`SampledLoop` (validated, every array C-contiguous, writable
float64) for the single-run kernels, the sweep and, through :func:`t_omega_h` and
:func:`zoh_matrices`, the C code of ``higs codegen``. The three constants the bit-identity of
simulator and generated C rests on are formed here and nowhere else:

- ``T = 1 / sample_rate_hz`` (:func:`sample_period`);
- ``t_omega_h = T * omega_h``, one rounded product per channel (:func:`t_omega_h`);
- the exact zero-order-hold matrices ``Ad, Bd`` of :func:`higs_cli.lti.zoh` at ``T`` (:func:`zoh_matrices`).

No numba here: codegen and the lazy CLI import this module without compiling anything.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from higs_cli.controller import Controller
from higs_cli.errors import ArgumentError, InputError
from higs_cli.plant import Implementation, StateSpace
from higs_cli.sim.scenarios import Scenario

# The one rule for the back end of a single run (:func:`accelerated`): the shape-specialized
# accelerator (:mod:`higs_cli.sim.codegen_single`) only for runs of at least this many multiply-adds
# (samples x n (n + m)); everything else runs the generic kernel, compiled once per install. An
# accelerator costs ~5 s of compilation once per shape and machine, the generic kernel does
# 3e8-1e9 multiply-adds/s: below ~2e10 the first run of a new shape would cost more than 1.5x a warm
# one. Both give the same bits: the rule changes only the speed.
ACCELERATE_MIN_WORK = 20_000_000_000
ACCELERATE_MAX_STATES = 16        # the unrolled source grows as n^2; larger plants: generic only

CTYPE = {None: 0, "higs": 1, "multi_higs": 1, "cascade_higs": 2}   # 0 open loop, 1 one HIGS per channel, 2 cascade


def sample_period(sample_rate_hz: float) -> float:
    """``T = 1 / sample_rate_hz`` (s)."""
    return 1.0 / float(sample_rate_hz)


def t_omega_h(sample_rate_hz: float, omega_h) -> np.ndarray:
    """``T * omega_h`` per channel (any shape), each a single rounded double product."""
    return sample_period(sample_rate_hz) * np.asarray(omega_h, float)


def zoh_matrices(ss: StateSpace, sample_rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold ``(Ad, Bd)`` of ``ss`` at ``T = 1 / sample_rate_hz``, C-contiguous."""
    from higs_cli.lti import zoh

    Ad, Bd = zoh(ss, sample_period(sample_rate_hz))
    return _own(Ad), _own(Bd)


def project(cand: float, b: float) -> float:
    """Clip ``cand`` to the interval between 0 and ``b``: the projection of the HIGS step.

    ``lo = b if b < 0 else 0``, ``hi = b if b > 0 else 0``, then ``hi if cand > hi else (lo if
    cand < lo else cand)``: compare-selects only, the order the C code of ``higs codegen`` has.
    Plain Python here (the continuous engine calls it); :mod:`higs_cli.sim.kernels` compiles
    this very function into its kernels.
    """
    lo = b if b < 0.0 else 0.0
    hi = b if b > 0.0 else 0.0
    return hi if cand > hi else (lo if cand < lo else cand)


def _own(a, dtype=float) -> np.ndarray:
    """A C-contiguous writable array (the kernels' compiled signatures take no read-only arrays)."""
    a = np.asarray(a, dtype)
    return a if a.flags.c_contiguous and a.flags.writeable else np.array(a, dtype, order="C")


def sample_times(scenario: Scenario, sample_rate_hz: float) -> np.ndarray:
    """Sample instants ``k T`` in ``[0, duration]``."""
    N = int(np.floor(scenario.duration_s * sample_rate_hz * (1 + 1e-12))) + 1
    return np.arange(N) * sample_period(sample_rate_hz)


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
    from higs_cli.lti import dc_gain

    wmax = float(np.max(np.abs(w), initial=0.0))
    try:
        g = float(np.max(np.abs(dc_gain(ss)), initial=0.0)) * ss.n_inputs
    except np.linalg.LinAlgError:
        g = float(np.linalg.norm(ss.C, 2) * np.linalg.norm(ss.B, 2) + np.linalg.norm(ss.D, 2))
    scale = max(g * wmax, float(np.linalg.norm(ss.C, 2) * np.linalg.norm(x0)), float(np.linalg.norm(ss.D, 2)) * wmax)
    return 1e300 if scale == 0.0 or not np.isfinite(scale) else 1e8 * scale


@dataclass(frozen=True, eq=False)
class SampledLoop:
    """One sampled loop, everything a kernel reads (the one kernel interface).

    Attributes
    ----------
    Ad, Bd : (n, n), (n, m)
        Exact ZOH plant at ``T``.
    C, D : (p, n), (p, m)
        Output map (``D = 0`` in closed loop).
    t, w : (N,), (N, m)
        Sample instants and the scenario input at them.
    x0 : (n,)
        Initial plant state.
    ctype : int
        0 open loop (``u = w``), 1 one HIGS per channel, 2 SISO cascade (see :data:`CTYPE`).
    k_h, t_omega_h : (c,)
        HIGS gains and ``T * omega_h`` (empty for an open loop).
    delay : int
        Computation delay, samples.
    limit : (m,)
        Controller output limit per channel (inf = none).
    ybound : float
        |y| beyond which the run counts as diverged.
    T : float
        Sample period (s).
    """

    Ad: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    D: np.ndarray
    t: np.ndarray
    w: np.ndarray
    x0: np.ndarray
    ctype: int
    k_h: np.ndarray
    t_omega_h: np.ndarray
    delay: int
    limit: np.ndarray
    ybound: float
    T: float

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """(states n, inputs m, outputs p, HIGS states c)."""
        return self.Ad.shape[0], self.Bd.shape[1], self.C.shape[0], self.k_h.size

    @property
    def samples(self) -> int:
        return int(self.t.size)


def accelerated(loop: "SampledLoop") -> bool:
    """True when a single run of ``loop`` uses the generated accelerator (see ACCELERATE_MIN_WORK)."""
    n, m, _, _ = loop.shape
    return n <= ACCELERATE_MAX_STATES and loop.samples * n * (n + m) >= ACCELERATE_MIN_WORK


def sampled_loop(ss: StateSpace, controller: Controller | None, scenario: Scenario,
                 implementation: Implementation, source: str = "plant", inputs=None) -> SampledLoop:
    """Validate and build the :class:`SampledLoop` of ``ss`` with ``controller`` (None: open loop).

    ``inputs``: the ``(t, w)`` of a loop built from the same scenario and sample rate, shared
    instead of computed again (the open and closed loop of one simulation hold one copy).
    """
    fs = implementation.sample_rate_hz
    if fs is None or not fs > 0:
        raise InputError("implementation", "sample_rate_hz", "needed by the discrete engine (a positive number, Hz)")
    n, m, p = ss.n_states, ss.n_inputs, ss.n_outputs
    Ad, Bd = zoh_matrices(ss, fs)
    if inputs is None:
        t = sample_times(scenario, fs)
        w = _own(scenario.input_at(t, m))
    else:
        t, w = inputs
    x0 = np.zeros(n)
    if scenario.x0 is not None:
        if len(scenario.x0) != n:
            raise ArgumentError("scenario.x0", f"expected {n} numbers (one per plant state), got {len(scenario.x0)}")
        x0 = _own(scenario.x0)
    ctype = CTYPE[None if controller is None else controller.type]
    if controller is None:
        k_h, t_om = np.zeros(0), np.zeros(0)
    else:
        if np.any(ss.D != 0):
            raise InputError(source, "state_space.D", "the discrete HIGS loop needs D = 0 (a feedthrough makes "
                             "e_{k+1} depend on u_{k+1} through the projection: an algebraic loop)")
        if p != m or (ctype == 1 and len(controller.k_h) != p) or (ctype == 2 and p != 1):
            raise InputError("controller", "controller.k_h", f"does not fit a plant with {p} outputs x {m} inputs")
        k_h = _own(controller.k_h)
        t_om = _own(t_omega_h(fs, controller.omega_h))
    return SampledLoop(Ad=Ad, Bd=Bd, C=_own(ss.C), D=_own(ss.D), t=t, w=w, x0=x0, ctype=ctype, k_h=k_h,
                       t_omega_h=t_om, delay=int(implementation.delay_samples or 0),
                       limit=_own(output_limits(implementation, m)), ybound=float(divergence_bound(ss, w, x0)),
                       T=sample_period(fs))
