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
