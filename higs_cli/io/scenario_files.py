"""Scenario arguments (as the API and the command line give them), and input signals from CSV
files, validated.

Every problem raises :class:`~higs_cli.errors.ArgumentError` naming the argument, or
:class:`InputError` naming the file and field (one line, exit 2), and what was expected.

CSV format for the ``file`` scenario: a header ``t,w1,w2,...`` then one row per time; ``t`` in
seconds, strictly increasing, starting at or before 0; one ``w`` column (applied to every driven
channel) or one per plant input. Between rows the input is linearly interpolated; before the
first and after the last row it is held.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Sequence

import numpy as np

from higs_cli.errors import ArgumentError, InputError
from higs_cli.sim.scenarios import SCENARIOS, Scenario

MAX_ROWS = 5_000_000
MAX_FILE_BYTES = 256 * 1024 * 1024
MAX_SAMPLES = 20_000_000   # per run (memory: about 15 doubles per sample are kept)


def read_input_csv(path: str | os.PathLike, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Read ``t,w1,...`` from ``path``; returns ``(t (N,), w (N, m))``.

    Streamed: each row is checked and converted as it is read (chunks of float64), so memory stays
    near the 8 bytes per value of the result and reading stops at the first row past MAX_ROWS.
    """
    src = str(path)
    p = Path(path)
    import io

    from higs_cli.io.safe_paths import open_input

    if not os.path.lexists(p):
        raise InputError(src, "", "file not found")
    head: list[str] | None = None
    chunks: list[np.ndarray] = []
    buf: list[list[float]] = []
    n = 0
    try:  # regular files only, size checked first
        with open_input(p, src, "", max_bytes=MAX_FILE_BYTES, what="a CSV file") as raw, \
                io.TextIOWrapper(raw, encoding="utf-8", newline="") as fh:
            reader = csv.reader(fh)
            for r in reader:
                if not r or (len(r) == 1 and not r[0].strip()):
                    continue  # blank lines are not rows
                if head is None:
                    head = _csv_header(src, r, m)
                    continue
                n += 1
                if n > MAX_ROWS:
                    raise InputError(src, "rows", f"expected at most {MAX_ROWS} rows, got more")
                buf.append(_csv_row(src, r, n + 1, head))
                if len(buf) == 8192:  # a small Python buffer, then float64 chunks
                    chunks.append(np.array(buf, dtype=float))
                    buf = []
    except UnicodeDecodeError as exc:
        raise InputError(src, "", f"not a readable CSV file: expected UTF-8 text, found the byte "
                         f"0x{exc.object[exc.start]:02x}") from None
    except csv.Error:  # the csv module's text names no row; ours does
        raise InputError(src, f"row {reader.line_num}", "not a readable CSV row (a NUL byte, an unclosed quote "
                         f"or a field longer than {csv.field_size_limit()} characters)") from None
    if head is None:
        raise InputError(src, "header", "expected a header line 't,w1,...', the file is empty")
    if n < 2:
        raise InputError(src, "rows", f"expected at least 2 data rows, got {n}")
    arr = np.concatenate([*chunks, np.array(buf, dtype=float).reshape(-1, len(head))]) if chunks \
        else np.array(buf, dtype=float)
    t = arr[:, 0]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        raise InputError(src, f"row {bad[0] + 3}, column t", "times must be strictly increasing")
    if t[0] > 0:
        raise InputError(src, "row 2, column t", f"the first time must be <= 0, got {t[0]:g}")
    w = arr[:, 1:]
    if len(head) == 2 and m > 1:
        w = np.repeat(w, m, axis=1)
    return t, w


def _csv_header(src: str, row: list[str], m: int) -> list[str]:
    head = [h.strip().lower() for h in row]
    if len(head) < 2 or head[0] != "t":
        raise InputError(src, "header", f"expected 't,w1,...' (first column t), got {','.join(row)[:60]!r}")
    ncol = len(head) - 1
    if ncol not in (1, m):
        raise InputError(src, "header", f"expected 1 or {m} input columns (the plant has {m} inputs), got {ncol}")
    return head


def _csv_row(src: str, row: list[str], line: int, head: list[str]) -> list[float]:
    """One data row as floats (``line``: its 1-based row number counting the header)."""
    if len(row) != len(head):
        raise InputError(src, f"row {line}", f"expected {len(head)} values, got {len(row)}")
    out = []
    for j, v in enumerate(row):
        try:
            x = float(v)
        except ValueError:
            raise InputError(src, f"row {line}, column {head[j]}", f"expected a number, got {v.strip()[:30]!r}") from None
        if not math.isfinite(x):
            raise InputError(src, f"row {line}, column {head[j]}", f"expected a finite number, got {v.strip()!r}")
        out.append(x)
    return out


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
