"""Simulation scenarios: what drives the loop.

Sign conventions (positive feedback, as in the paper):
    y = G(s) u,   e = y (the HIGS input),   u = HIGS(e) + w(t)
``w(t)`` is the scenario's input signal and always enters at the *plant input*:
- ``pulse``: an input-disturbance pulse train (the paper's experiment: 10 Hz, 0.1, 50 % duty);
- ``step``: a reference/command step applied at the plant input (feed-forward command);
- ``sine``, ``chirp``, ``file``: other input signals at the plant input;
- ``initial``: no input, the plant starts from ``x0`` (HIGS state 0).
Open loop runs the same ``w(t)`` with the controller removed (``u = w``).
The discrete engine samples ``w`` at the sample instants and holds it (ZOH), as a real-time
target that generates the signal does.

:func:`make_scenario` builds a validated scenario from the API's and the command line's arguments
(every problem an :class:`~higs_cli.errors.ArgumentError` naming the argument); the ``file``
scenario's CSV is read by :func:`higs_cli.io.scenario_files.read_input_csv`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from higs_cli.errors import ArgumentError, InputError

SCENARIOS = ("pulse", "step", "sine", "chirp", "file", "initial")
MAX_SAMPLES = 20_000_000   # per run (memory: about 15 doubles per sample are kept)


@dataclass(frozen=True)
class Scenario:
    """What drives the loop: the input ``w(t)`` at the plant input, or an initial state.

    Parameters
    ----------
    kind : str
        ``pulse`` (the paper's experiment), ``step``, ``sine``, ``chirp``, ``file`` or ``initial``.
    duration_s, amplitude, frequency_hz, duty, f1_hz, start_s : float
        Run length, signal amplitude, pulse/sine (chirp start) frequency, pulse duty cycle,
        chirp end frequency, step/pulse start time.
    channels : tuple of int, optional
        Driven plant inputs, 0-based (default all).
    x0 : tuple of float, optional
        Initial plant state for ``initial``.
    """

    kind: str = "pulse"
    duration_s: float = 0.2
    amplitude: float = 0.1
    frequency_hz: float = 10.0        # pulse / sine frequency; chirp start frequency
    duty: float = 0.5                 # pulse duty cycle
    f1_hz: float = 1000.0             # chirp end frequency
    start_s: float = 0.0              # step / pulse start time
    channels: tuple[int, ...] | None = None   # plant inputs driven (0-based); None = all
    x0: tuple[float, ...] | None = None       # 'initial': plant initial state
    file_t: np.ndarray | None = field(default=None, compare=False, repr=False)
    file_w: np.ndarray | None = field(default=None, compare=False, repr=False)   # (len(t), m)

    @property
    def piecewise_constant(self) -> bool:
        """True when w(t) is constant between :meth:`breakpoints` (exact arcs possible)."""
        return self.kind in ("pulse", "step", "initial")

    def _mask(self, m: int) -> np.ndarray:
        mask = np.zeros(m)
        idx = range(m) if self.channels is None else self.channels
        for i in idx:
            mask[i] = 1.0
        return mask

    def input_at(self, t: np.ndarray | float, m: int) -> np.ndarray:
        """w(t) for each time, shape (len(t), m). Right-continuous at pulse edges."""
        t = np.atleast_1d(np.asarray(t, float))
        mask = self._mask(m)
        k = self.kind
        if k == "initial":
            s = np.zeros_like(t)
        elif k == "step":
            s = np.where(t >= self.start_s, self.amplitude, 0.0)
        elif k == "pulse":
            period = 1.0 / self.frequency_hz
            tau = t - self.start_s
            phase = np.mod(tau, period)
            # the small tolerance keeps edges that fall exactly on sample instants deterministic
            s = np.where((tau >= 0) & (phase < self.duty * period - 1e-12 * period), self.amplitude, 0.0)
        elif k == "sine":
            s = self.amplitude * np.sin(2 * np.pi * self.frequency_hz * (t - self.start_s)) * (t >= self.start_s)
        elif k == "chirp":
            f0, f1, T = self.frequency_hz, self.f1_hz, self.duration_s
            tau = np.clip(t - self.start_s, 0, None)
            phase = 2 * np.pi * (f0 * tau + 0.5 * (f1 - f0) / T * tau ** 2)
            s = self.amplitude * np.sin(phase) * (t >= self.start_s)
        elif k == "file":
            assert self.file_t is not None and self.file_w is not None
            w = np.empty((t.size, m))
            for j in range(m):
                col = self.file_w[:, j] if self.file_w.shape[1] > 1 else self.file_w[:, 0]
                w[:, j] = np.interp(t, self.file_t, col, left=col[0], right=col[-1])
            return w
        else:  # pragma: no cover - validated at construction by the shell
            raise ValueError(f"unknown scenario {k!r}")
        return s[:, None] * mask[None, :]

    def breakpoints(self) -> np.ndarray:
        """Times in [0, duration] where w(t) jumps (pulse/step edges), sorted."""
        if self.kind == "step":
            return np.array([self.start_s]) if 0 <= self.start_s <= self.duration_s else np.array([])
        if self.kind == "pulse":
            period = 1.0 / self.frequency_hz
            n = int(np.floor((self.duration_s - self.start_s) / period)) + 1
            starts = self.start_s + period * np.arange(n)
            edges = np.sort(np.concatenate([starts, starts + self.duty * period]))
            return edges[(edges >= 0) & (edges <= self.duration_s)]
        return np.array([])

    def to_dict(self) -> dict[str, Any]:
        d = {"kind": self.kind, "duration_s": self.duration_s}
        if self.kind in ("pulse", "step", "sine", "chirp"):
            d["amplitude"] = self.amplitude
            d["start_s"] = self.start_s
        if self.kind in ("pulse", "sine", "chirp"):
            d["frequency_hz"] = self.frequency_hz
        if self.kind == "pulse":
            d["duty"] = self.duty
        if self.kind == "chirp":
            d["f1_hz"] = self.f1_hz
        if self.channels is not None:
            d["channels"] = list(self.channels)
        if self.x0 is not None:
            d["x0"] = list(self.x0)
        return d


def _positive(value: float | None, name: str, *, allow_zero: bool = False) -> None:
    if value is None:
        return
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        raise ArgumentError(name, f"expected a {'non-negative' if allow_zero else 'positive'} finite number, got {value:g}")


def make_scenario(kind: str, *, n_states: int, n_inputs: int, duration: float | None = None,
                  amplitude: float | None = None, frequency_hz: float | None = None,
                  duty: float | None = None, f1_hz: float | None = None, start_s: float | None = None,
                  input_file: str | None = None, x0: Sequence[float] | str | None = None,
                  channels: Sequence[int] | str | None = None,
                  sample_rate_hz: float | None = None) -> Scenario:
    """Build a validated :class:`Scenario` from keyword arguments.

    ``channels`` are 1-based plant inputs (as the user counts them); ``x0`` and ``channels``
    may be comma-separated strings.
    """
    if kind not in SCENARIOS:
        raise ArgumentError("scenario", f"expected one of {', '.join(SCENARIOS)}, got {kind!r}")
    for value, name in ((duration, "duration"), (frequency_hz, "frequency_hz"), (f1_hz, "f1_hz")):
        _positive(value, name)
    _positive(start_s, "start_s", allow_zero=True)
    if amplitude is not None and not math.isfinite(amplitude):
        raise ArgumentError("amplitude", f"expected a finite number, got {amplitude}")
    if duty is not None and not (0 < duty < 1):
        raise ArgumentError("duty", f"expected a number strictly between 0 and 1, got {duty:g}")
    for value, name, ok in ((duty, "duty", ("pulse",)), (f1_hz, "f1_hz", ("chirp",)),
                            (frequency_hz, "frequency_hz", ("pulse", "sine", "chirp")),
                            (input_file, "input_file", ("file",)), (x0, "x0", ("initial",)),
                            (amplitude, "amplitude", ("pulse", "step", "sine", "chirp"))):
        if value is not None and kind not in ok:
            raise ArgumentError(name, f"applies to the {' or '.join(ok)} scenario, not {kind}")
    kw: dict = {"kind": kind}
    for key, value in (("duration_s", duration), ("amplitude", amplitude), ("frequency_hz", frequency_hz),
                       ("duty", duty), ("f1_hz", f1_hz), ("start_s", start_s)):
        if value is not None:
            kw[key] = float(value)
    if channels is not None:
        ch = _int_list(channels, "channels")
        if not ch or len(set(ch)) != len(ch) or min(ch) < 1 or max(ch) > n_inputs:
            raise ArgumentError("channels", f"expected distinct plant inputs between 1 and {n_inputs}, got {channels}")
        kw["channels"] = tuple(c - 1 for c in ch)
    if kind == "file":
        if input_file is None:
            raise ArgumentError("input_file", "needed by the file scenario (a CSV file with header t,w1,...)")
        from higs_cli.io.scenario_files import read_input_csv

        t, w = read_input_csv(input_file, n_inputs)
        kw["file_t"], kw["file_w"] = t, w
        if duration is None:
            if t[-1] <= 0:
                raise InputError(str(input_file), "column t", "the last time must be > 0 (or give a duration)")
            kw["duration_s"] = float(t[-1])
    if kind == "initial":
        if x0 is None:
            raise ArgumentError("x0", f"needed by the initial scenario: {n_states} numbers (the plant state)")
        vals = _float_list(x0, "x0")
        if len(vals) != n_states:
            raise ArgumentError("x0", f"expected {n_states} numbers (one per plant state), got {len(vals)}")
        kw["x0"] = tuple(vals)
    sc = Scenario(**kw)
    if sc.start_s > sc.duration_s:
        raise ArgumentError("start_s", f"expected a start time within the duration ({sc.duration_s:g} s)")
    if sample_rate_hz is not None and sc.duration_s * sample_rate_hz > MAX_SAMPLES:
        raise ArgumentError("duration", f"{sc.duration_s:g} s at {sample_rate_hz:g} Hz is "
                         f"{sc.duration_s * sample_rate_hz:.3g} samples; at most {MAX_SAMPLES:.0e} per run")
    return sc


def _float_list(obj: Sequence[float] | str, name: str) -> list[float]:
    items = obj.split(",") if isinstance(obj, str) else list(obj)
    out = []
    for v in items:
        try:
            x = float(v)
        except (TypeError, ValueError):
            raise ArgumentError(name, f"expected comma-separated numbers, got {str(v).strip()[:30]!r}") from None
        if not math.isfinite(x):
            raise ArgumentError(name, f"expected finite numbers, got {str(v).strip()!r}")
        out.append(x)
    return out


def _int_list(obj: Sequence[int] | str, name: str) -> list[int]:
    vals = _float_list(obj, name)
    if any(v != int(v) for v in vals):
        raise ArgumentError(name, f"expected whole numbers, got {obj}")
    return [int(v) for v in vals]
