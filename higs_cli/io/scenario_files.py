"""Input signals from CSV files (the ``file`` scenario), validated.

Every problem raises :class:`~higs_cli.errors.InputError` naming the file and field (one line,
exit 2) and what was expected. The scenario arguments themselves are validated by
:func:`higs_cli.sim.scenarios.make_scenario`, which reads the file through :func:`read_input_csv`.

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

import numpy as np

from higs_cli.errors import InputError

MAX_ROWS = 5_000_000
MAX_FILE_BYTES = 256 * 1024 * 1024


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

