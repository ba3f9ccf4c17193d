"""``simulate``: open and closed loop on one scenario, metrics, invariants, DC gain change."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from higs_cli.controller import Controller
from higs_cli.display import Display
from higs_cli.errors import ArgumentError, InputError, NegativeResult
from higs_cli.plant import Implementation, Plant
from higs_cli.sim.scenarios import Scenario
from higs_cli.sim.trajectory import Trajectory

ENGINES = ("discrete", "continuous")


@dataclass(frozen=True, repr=False)
class SimResult(Display):
    """Open and closed loop on one scenario (``to_dict()`` gives everything but the time series).

    Attributes
    ----------
    open_loop, closed_loop : Trajectory
        Time series ``t``, ``y``, ``u``, ``w``, ``x`` of each run.
    metrics : dict
        ``{"open_loop": [OutputMetrics], "closed_loop": [...]}``, one entry per output.
    invariants : dict
        The sector and dissipation checks along the closed-loop run.
    dc_gain_change : dict or None
        The closed-loop DC gain against the open loop.
    engine : str
        ``discrete`` (the sampled controller) or ``continuous`` (exact hybrid loop).
    """

    open_loop: Trajectory
    closed_loop: Trajectory
    metrics: dict[str, list]          # {"open_loop": [OutputMetrics], "closed_loop": [...]}
    invariants: dict[str, Any]
    dc_gain_change: dict[str, Any] | None
    engine: str
    sample_rate_hz: float | None
    steps: int
    diverged: bool
    scenario: Scenario
    implementation: Implementation
    controller: Controller
    notes: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        imp = self.implementation
        return {
            "engine": self.engine,
            "sample_rate_hz": self.sample_rate_hz,
            "steps": self.steps,
            "diverged": self.diverged,
            "scenario": self.scenario.to_dict(),
            "controller": self.controller.to_dict(),
            "implementation": {"sample_rate_hz": imp.sample_rate_hz, "delay_samples": imp.delay,
                               "output_limit": list(imp.output_limit) if imp.output_limit else None},
            "metrics": {k: [m.to_dict() for m in v] for k, v in self.metrics.items()},
            "invariants": self.invariants,
            "dc_gain_change": self.dc_gain_change,
            "notes": list(self.notes),
        }


def _levels(G0, ctrl_type, k_h, tr: Trajectory, scenario: Scenario, limit):
    from higs_cli.sim.batch import settled_levels
    from higs_cli.sim.metrics import segment_inputs, segment_starts

    if G0 is None or scenario.kind not in ("pulse", "step"):
        return None
    seg = segment_starts(tr.w, scenario)
    return settled_levels(G0, ctrl_type, k_h, segment_inputs(tr.w, seg), limit)


def _check_finite(tr: Trajectory, label: str) -> None:
    if tr.diverged or not (np.all(np.isfinite(tr.y)) and (tr.x is None or np.all(np.isfinite(tr.x)))):
        t_end = float(tr.t[-1]) if tr.t.size else 0.0
        raise NegativeResult(f"the {label} diverged at t = {t_end:.6g} s (output beyond 1e8 times its "
                             "expected scale); nothing was written")


def _check_budget(plant: Plant, controller: Controller, scenario: Scenario, engine: str,
                  implementation: Implementation | None, imp: Implementation, extra: dict) -> None:
    """Refuse a run whose MEASURED memory or time per sample, times its samples, passes the
    documented bounds (:mod:`higs_cli.io.budget`), before anything of its size is allocated."""
    import math
    from dataclasses import replace

    from higs_cli.errors import HigsError
    from higs_cli.io.budget import MAX_CONTINUOUS_SAMPLES, check_run_budget, probing

    if probing() or not (scenario.duration_s > 0) or plant.ss is None:
        return
    if engine == "discrete":
        if imp.sample_rate_hz is None:
            return  # the engine reports the missing rate
        rate = float(imp.sample_rate_hz)
    else:
        from higs_cli.sim.continuous import default_output_dt
        from higs_cli.sim.continuous_budget import check_continuous_input, check_continuous_steps

        check_continuous_input(scenario)  # before the engine builds the input segments
        check_continuous_steps(plant.ss, controller, scenario, source=plant.source_file or plant.name)

        try:
            rate = float(imp.sample_rate_hz) if imp.sample_rate_hz else 1.0 / default_output_dt(plant.ss, controller, scenario)
        except (np.linalg.LinAlgError, OverflowError, ZeroDivisionError):
            return  # the engine itself reports a loop it cannot build

    def run(n: int) -> None:
        T = n / rate
        try:
            simulate(plant, controller, replace(scenario, duration_s=T, start_s=min(scenario.start_s, T / 2)),
                     engine=engine, implementation=implementation, **extra)
        except HigsError:
            pass  # a short run that fails still measured its allocations; the full run reports it

    check_run_budget(run, scenario.duration_s * rate, argument="scenario.duration_s",
                     what=f"the {engine} engine on {scenario.duration_s:g} s at {rate:g} samples/s",
                     probe=(20000, 60000) if engine == "discrete" else (400, 1200),  # continuous: ~1 ms/sample
                     max_samples=math.inf if engine == "discrete" else MAX_CONTINUOUS_SAMPLES,
                     per_unit=rate, unit=" s")


def simulate(plant: Plant, controller: Controller, scenario: Scenario, *, engine: str = "discrete",
             implementation: Implementation | None = None, certificate_Y: np.ndarray | None = None,
             progress: Callable[[str], None] | None = None, loop_certificate: Any = None) -> SimResult:
    """Simulate ``plant`` open loop and with ``controller`` on ``scenario``.

    The implementation is ``plant.implementation`` merged with ``controller.implementation``,
    then with ``implementation``. ``engine="discrete"`` runs the sampled controller (needs a
    sample rate); ``"continuous"`` the event-driven exact hybrid loop. Raises
    :class:`NegativeResult` when a run diverges, :class:`InputError` for bad inputs.
    """
    from higs_cli.io.files import check_controller_fits
    from higs_cli.lti import dc_gain
    from higs_cli.sim.discrete import output_limits, simulate_discrete
    from higs_cli.sim.invariants import check_invariants
    from higs_cli.sim.metrics import dc_gain_change, output_metrics

    src = plant.source_file or plant.name
    if engine not in ENGINES:
        raise ArgumentError("engine", f"expected one of {', '.join(ENGINES)}, got {engine!r}")
    if plant.ss is None:
        raise InputError(src, "state_space", "simulation needs a state-space model (this plant has only FRD data)")
    check_controller_fits(plant, controller)
    ss = plant.ss
    imp = plant.implementation.merged(controller.implementation).merged(implementation)
    say = progress or (lambda _msg: None)
    notes: list[str] = list(plant.notes)  # what reading the file did to the model (a descriptor E applied)
    _check_budget(plant, controller, scenario, engine, implementation, imp,
                  dict(certificate_Y=certificate_Y, loop_certificate=loop_certificate))
    if engine == "discrete":
        if imp.sample_rate_hz is None:
            raise InputError(src, "implementation.sample_rate_hz",
                             "needed by the discrete engine (set it in the plant or controller file)")
        # only what the metrics, checks and reports read: y and u of both loops, x_h, e (= y, the
        # same array) and the mode of the closed loop, x when a certificate's storage is evaluated;
        # one t and w for both (MEMS: 13 doubles per sample, 17 with x)
        say("open loop")
        ol = simulate_discrete(ss, None, scenario, imp, store=("y", "u"))
        _check_finite(ol, "open loop")
        say("closed loop")
        wants_x = certificate_Y is not None or loop_certificate is not None
        cl = simulate_discrete(ss, controller, scenario, imp, source=src, inputs=(ol.t, ol.w),
                               store=("y", "u", "x_h", "e", "mode") + (("x",) if wants_x else ()))
        notes.append(f"sampled controller at {imp.sample_rate_hz:g} Hz, ZOH, integrate-then-project HIGS, "
                     f"delay {imp.delay} sample(s)")
    else:
        try:
            from higs_cli.sim.continuous import simulate_continuous
        except ImportError as exc:
            raise ArgumentError("engine", f"the continuous engine is not available ({exc})") from None
        if imp.delay_samples or imp.output_limit is not None:
            notes.append("continuous engine: delay and output limit of the implementation are not modelled")
        # both loops on one output grid: the sample grid when a rate is known, else the engine's
        dt = 1.0 / imp.sample_rate_hz if imp.sample_rate_hz else None
        say("closed loop")
        try:
            cl = simulate_continuous(ss, controller, scenario, output_dt=dt, source=src)
        except (np.linalg.LinAlgError, OverflowError):  # e.g. k_h = 1e300: Inf in the loop matrices
            raise InputError(controller.source_file or controller.name or "controller", "controller.k_h",
                             f"expected gains whose continuous-time loop matrices are finite: k_h = "
                             f"{', '.join(f'{k:g}' for k in controller.k_h)} times the plant's C and B "
                             "overflows double precision") from None
        _check_finite(cl, "closed loop")
        if dt is None and cl.t.size > 1:
            dt = float(cl.t[1] - cl.t[0])
        say("open loop")
        ol = simulate_continuous(ss, None, scenario, output_dt=dt, source=src)
        _check_finite(ol, "open loop")
        notes.append("exact continuous-time hybrid loop (no sampling)")
    _check_finite(cl, "closed loop")
    say("metrics")
    try:
        G0 = dc_gain(ss)
        if not np.all(np.isfinite(G0)):
            G0 = None
    except np.linalg.LinAlgError:
        G0 = None
    limit = output_limits(imp, ss.n_inputs) if engine == "discrete" else np.full(ss.n_inputs, np.inf)
    names = plant.output_names()
    m_ol = output_metrics(ol.t, ol.y, ol.w, scenario, levels=_levels(G0, None, None, ol, scenario, limit), names=names)
    lev_cl = _levels(G0, controller.type, controller.k_h, cl, scenario, limit)
    m_cl = output_metrics(cl.t, cl.y, cl.w, scenario, levels=lev_cl, names=names)
    if G0 is None:
        notes.append("det A = 0: settled levels taken from the end of each segment")
    inv = check_invariants(cl, ss, controller, certificate_Y=certificate_Y, input_free=scenario.kind == "initial")
    dcc = dc_gain_change(G0, controller.type, controller.k_h) if G0 is not None else None
    if loop_certificate is not None:  # the certificate judges its W along the run (higs_cli.loop.runs)
        notes.append(loop_certificate.run_note(cl, ss=ss, omega_h=controller.omega_h,
                                               input_free=scenario.kind == "initial"))
    return SimResult(open_loop=ol, closed_loop=cl, metrics={"open_loop": m_ol, "closed_loop": m_cl},
                     invariants=inv, dc_gain_change=dcc, engine=engine,
                     sample_rate_hz=imp.sample_rate_hz if engine == "discrete" else None,
                     steps=int(cl.t.size), diverged=False, scenario=scenario, implementation=imp,
                     controller=controller, notes=tuple(notes))
