"""Memory and time budgets of a request, from MEASURED bytes and seconds per sample.

A long simulation allocates per sample (trajectories, metrics, invariants). Instead of assuming a
size per sample, :func:`check_run_budget` runs the same request twice on short durations (a few
thousand samples) under :mod:`tracemalloc`, takes the growth of the peak per sample (the slope, so
fixed costs cancel) and the time per sample, and refuses the full request before it allocates when
the projected peak passes :data:`MAX_BYTES` or the projected time passes :data:`MAX_SECONDS`.
numpy reports its array allocations to tracemalloc, so the measurement sees the arrays.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable

from higs_cli.errors import ArgumentError

# documented bound on the projected (traced) peak of one run: 1.1 GiB of arrays, so that the
# process stays below 2 GB resident with the interpreter, the libraries and `simulate --out`
# (its files and plot: about 40 % more at the limit; benchmarks/bench_memory.py)
MAX_BYTES = 1.1 * 1024**3
MAX_SECONDS = 6 * 3600.0         # documented bound on the projected time of one run
# output samples per loop of the continuous engine (event-driven, 1-2 ms per sample for open +
# closed loop on the MEMS pulse on the development machine: a run at this cap takes minutes, and
# benchmarks/bench_memory.py runs it)
MAX_CONTINUOUS_SAMPLES = 100_000
# the two short runs; requests below 4x the longer one pass at once. Long enough that every
# per-sample cost has set in (at 2000/6000 samples the slope was half the one at 20000/60000)
PROBE_SAMPLES = (20000, 60000)

_STATE = threading.local()


@dataclass(frozen=True)
class Budget:
    """A projected cost: bytes and seconds for ``samples`` samples, from the measured slopes."""

    samples: float
    bytes_per_sample: float
    seconds_per_sample: float
    base_bytes: float

    @property
    def peak_bytes(self) -> float:
        return self.base_bytes + self.bytes_per_sample * self.samples

    @property
    def seconds(self) -> float:
        return self.seconds_per_sample * self.samples


def probing() -> bool:
    """True while a probe run is under way (engines skip their own budget check then)."""
    return bool(getattr(_STATE, "probing", False))


def measure(run: Callable[[int], Any], samples: tuple[int, int] = PROBE_SAMPLES) -> tuple[float, float, float]:
    """``(bytes per sample, seconds per sample, base bytes)`` of ``run(n)`` from two short runs."""
    import tracemalloc

    peaks, times = [], []
    started = tracemalloc.is_tracing()
    _STATE.probing = True
    try:
        run(max(1, samples[0] // 10))  # warm-up: imports, compiled kernels and caches are not per sample
        for n in samples:
            if not started:
                tracemalloc.start()
            tracemalloc.reset_peak()
            base = tracemalloc.get_traced_memory()[0]
            t0 = time.perf_counter()
            run(n)
            times.append(time.perf_counter() - t0)
            peaks.append(tracemalloc.get_traced_memory()[1] - base)
            if not started:
                tracemalloc.stop()
    finally:
        _STATE.probing = False
    dn = samples[1] - samples[0]
    per = max(0.0, (peaks[1] - peaks[0]) / dn)
    # the larger of slope and average: a run whose fixed part hides the growth still counts
    per = max(per, peaks[1] / samples[1] * 0.5)
    sec = max(0.0, (times[1] - times[0]) / dn, times[1] / samples[1] * 0.5)
    return per, sec, max(0.0, peaks[0] - per * samples[0])


def floor3(x: float) -> float:
    """``x`` rounded DOWN to three significant digits (a largest accepted value stays accepted)."""
    if not (math.isfinite(x) and x > 0):
        return 0.0 if not x > 0 else x
    q = 10.0 ** (math.floor(math.log10(x)) - 2)
    v = math.floor(x / q) * q
    return float(f"{v:.3g}") if float(f"{v:.3g}") <= x else v


def largest(samples: float, per_unit: float | None, unit: str) -> str:
    """'up to about N samples' or, with ``per_unit`` samples per unit of the argument, its value."""
    if per_unit and per_unit > 0:
        return f"the largest accepted value is {floor3(samples / per_unit):g}{unit} ({floor3(samples):.3g} samples)"
    return f"up to about {floor3(samples):.3g} samples"


def check_run_budget(run: Callable[[int], Any], samples: float, *, argument: str, what: str,
                     max_bytes: float = MAX_BYTES, max_seconds: float = MAX_SECONDS,
                     probe: tuple[int, int] = PROBE_SAMPLES, max_samples: float = math.inf,
                     per_unit: float | None = None, unit: str = "") -> Budget | None:
    """Refuse a request of ``samples`` samples whose projected peak or time is past the bounds.

    Parameters
    ----------
    run : callable
        ``run(n)`` performs the same request on ``n`` samples (a short version of it).
    samples : float
        Samples the full request needs.
    argument, what : str
        The argument named in the error (``scenario.duration_s``) and the request in words.
    probe : (int, int)
        The two probe lengths (smaller for slow engines, whose probes would cost minutes).
    max_samples : float
        A fixed cap on the samples (checked first, without a probe).
    per_unit, unit : float, str
        Samples per unit of ``argument`` (the sample rate for a duration) and the unit's suffix:
        the error then states the largest accepted value of the argument.

    Returns
    -------
    Budget or None
        The projection (None when the request is small enough to need no probe, or a probe runs).

    Raises
    ------
    ArgumentError
        The projected peak passes ``max_bytes`` or the projected time passes ``max_seconds``.
    """
    if probing():
        return None
    if not math.isfinite(samples):
        raise ArgumentError(argument, f"{what}: the request needs infinitely many samples")
    if samples > max_samples:
        raise ArgumentError(argument, f"{what} needs {samples:.3g} samples; at most {max_samples:.3g} per run: "
                            + largest(max_samples, per_unit, unit))
    if not samples > 4 * probe[1]:
        return None
    per, sec, base = measure(run, probe)
    b = Budget(samples, per, sec, base)
    if b.peak_bytes > max_bytes:
        raise ArgumentError(argument, f"{what} needs {samples:.3g} samples, about {b.peak_bytes / 2**30:.3g} GiB "
                            f"(measured {per:.0f} bytes per sample); at most {max_bytes / 2**30:g} GiB per run: "
                            + largest(min(max_samples, max(0.0, (max_bytes - base) / max(per, 1e-9))), per_unit, unit))
    if b.seconds > max_seconds:
        raise ArgumentError(argument, f"{what} needs {samples:.3g} samples, about {b.seconds / 3600:.3g} h "
                            f"(measured {sec * 1e6:.3g} us per sample); at most {max_seconds / 3600:g} h per run: "
                            + largest(min(max_samples, max_seconds / max(sec, 1e-12)), per_unit, unit))
    return b


# ---------------------------------------------------------------- continuous engine: input work
# Input segments per run of the continuous engine: each pulse edge (or chirp interpolation knot)
# starts a new exact arc (a settle, a mode lookup, a guard scan), about the cost of one output
# sample, and the segments are built up front: 4e8 of them (a 1e9 Hz pulse over 0.2 s) end in a
# MemoryError after a minute. Same bound as the output samples.
MAX_CONTINUOUS_SEGMENTS = MAX_CONTINUOUS_SAMPLES
# the chirp's interpolation knots are 0.2 / omega_max apart (higs_cli.sim.continuous_model._chirp_exo)
CHIRP_KNOTS_PER_RAD = 1 / 0.2


def continuous_input_work(scenario: Any) -> tuple[float, float]:
    """``(input segments, mode switches implied)`` of a continuous-engine run, from the scenario alone.

    Counted in closed form (nothing of the run's size is built). Segments: two per pulse period
    (its edges), the chirp's interpolation knots, one per input-file row. Switches implied: a HIGS element whose input
    crosses zero with its state away from zero is projected into gain mode there, so an element
    driven by a sine or chirp switches at least twice per period: ``2 x periods`` (one element
    counted, a lower bound); pulses imply none for sure.
    """
    T, kind = float(scenario.duration_s), scenario.kind
    active = max(0.0, T - max(0.0, float(getattr(scenario, "start_s", 0.0))))
    if kind == "pulse":
        return 2.0 * float(scenario.frequency_hz) * active + 2.0, 0.0
    if kind == "chirp":
        f_hi = max(float(scenario.frequency_hz), float(scenario.f1_hz))
        periods = 0.5 * (float(scenario.frequency_hz) + float(scenario.f1_hz)) * active
        return math.ceil(T * 2 * math.pi * f_hi * CHIRP_KNOTS_PER_RAD) + 2.0, 2.0 * periods
    if kind == "sine":
        return 2.0, 2.0 * float(scenario.frequency_hz) * active
    if kind == "file" and scenario.file_t is not None:   # one linear piece per row inside the run
        import numpy as np

        ft = np.asarray(scenario.file_t, float)
        return float(np.count_nonzero((ft > 0) & (ft < T))) + 2.0, 0.0
    return 2.0, 0.0


def check_continuous_input(scenario: Any) -> None:
    """Refuse a continuous-engine run whose input implies more segments or switches than one run
    takes (before the engine builds anything), naming the frequency argument that sets them.

    Raises
    ------
    ArgumentError
        ``scenario.frequency_hz`` (pulse, sine, a chirp starting high) or ``scenario.f1_hz``
        (a chirp ending high), with the largest accepted value at this duration; ``input_file``
        (an input file with too many rows inside the run).
    """
    from higs_cli.sim.continuous import simulate_continuous

    # the switches a run may make before the engine calls it Zeno-like (its one definition)
    max_switches = simulate_continuous.__kwdefaults__["max_events"]
    segments, switches = continuous_input_work(scenario)
    kind, f0 = scenario.kind, float(scenario.frequency_hz)
    arg = "scenario.f1_hz" if kind == "chirp" and float(scenario.f1_hz) > f0 else "scenario.frequency_hz"
    f = float(scenario.f1_hz) if arg == "scenario.f1_hz" else f0
    T = float(scenario.duration_s)
    active = max(1e-300, T - max(0.0, float(getattr(scenario, "start_s", 0.0))))
    what = f"the continuous engine on a {f:g} Hz {kind} over {T:g} s"
    if kind == "file" and segments > MAX_CONTINUOUS_SEGMENTS:
        raise ArgumentError("input_file", f"the continuous engine needs one input segment per row of the input "
                            f"file inside the run, {segments - 2:.0f} rows in {T:g} s; at most "
                            f"{MAX_CONTINUOUS_SEGMENTS:.3g} per run (use the discrete engine, or fewer rows)")
    if segments > MAX_CONTINUOUS_SEGMENTS:
        per_hz = 2 * active if kind == "pulse" else T * 2 * math.pi * CHIRP_KNOTS_PER_RAD
        raise ArgumentError(arg, f"{what} needs {segments:.3g} input segments "
                            f"({'two per period' if kind == 'pulse' else 'interpolation knots'}); at most "
                            f"{MAX_CONTINUOUS_SEGMENTS:.3g} per run: the largest accepted value is "
                            f"{floor3((MAX_CONTINUOUS_SEGMENTS - 2) / per_hz):g} Hz at this duration "
                            "(or use the discrete engine)")
    if switches > max_switches:
        per_hz = active if kind == "chirp" else 2 * active       # switches per Hz of the argument
        others = min(f0, float(scenario.f1_hz)) * active if kind == "chirp" else 0.0
        raise ArgumentError(arg, f"{what} implies at least {switches:.3g} HIGS mode switches (two per period "
                            f"of the input); at most {max_switches:.3g} per run: the largest accepted "
                            f"value is {floor3(max(0.0, max_switches - others) / per_hz):g} Hz at this "
                            "duration (or use the discrete engine)")


# Guard-sampling steps per run of the continuous engine. Its step is at most 2 N_FINE / ||M||_1
# (the Taylor conditioning bound of higs_cli.sim.continuous), so T ||M||_1 / (2 N_FINE) is a LOWER
# bound on the steps a run takes: refusing past it never refuses a run that would fit. A sanity
# bound far above any physical loop (the MEMS loop takes about 3e4 steps in 0.2 s): it stops the
# absurd ones (omega_h = 1e300: 1e300 steps, which overflow instead of ending) before they start.
MAX_CONTINUOUS_STEPS = 1e9


def check_continuous_steps(ss: Any, controller: Any, scenario: Any, source: str = "plant") -> None:
    """Refuse a continuous-engine run whose loop is so fast that the guard steps it needs over the
    duration pass :data:`MAX_CONTINUOUS_STEPS` (or overflow), naming the gains that make it fast.

    ``source`` (the plant file) is named when the loop cannot be built at all (``D != 0``).

    Raises
    ------
    InputError
        ``controller.omega_h`` / ``controller.k_h`` of the controller file, with the loop's norm.
    """
    import numpy as np

    from higs_cli.errors import InputError
    from higs_cli.sim.continuous_model import N_FINE, LoopModel

    if controller is None:
        return
    from higs_cli.sim.trajectory import MODE_GAIN, MODE_INTEGRATOR

    model = LoopModel.build(ss, controller, scenario, source=source)
    with np.errstate(over="ignore", invalid="ignore"):
        norms = {modes: model.mode(modes).norm1 for modes in model._probe_modes()}
        norm = max(norms.values())
        steps = float(scenario.duration_s) * norm / (2 * N_FINE)
    if steps <= MAX_CONTINUOUS_STEPS:   # False for NaN/inf too
        return
    # all elements in integrator mode: the norm omega_h sets; in gain mode: the one k_h sets
    by_omega, by_gain = norms[(MODE_INTEGRATOR,) * model.nh], norms[(MODE_GAIN,) * model.nh]
    if not np.isfinite(by_gain):
        return  # k_h overflows the loop matrices: the engine refuses that, naming controller.k_h
    src = getattr(controller, "source_file", "") or getattr(controller, "name", "") or "controller"
    raise InputError(src, "controller.omega_h" if not by_gain >= by_omega else "controller.k_h", f"expected a loop the continuous engine can step through: with "
                     f"k_h = {', '.join(f'{k:g}' for k in controller.k_h)} and omega_h = "
                     f"{', '.join(f'{w:g}' for w in controller.omega_h)} the loop matrix has norm {norm:.3g} /s, "
                     f"so {scenario.duration_s:g} s needs more than {steps:.3g} steps (at most "
                     f"{MAX_CONTINUOUS_STEPS:.3g}; or use the discrete engine)")
