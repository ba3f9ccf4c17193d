"""Measured frequency-response files: CSV, NPZ and MAT.

CSV: header ``frequency,G11_re,G11_im,...`` (1-based output, input), or ``G11_mag,G11_phase_deg``
pairs (``G11_mag_db`` for dB). Indices above 9 are written ``G10_2`` style (``G{i}_{j}``).
NPZ / MAT: ``frequency`` (nf,) and complex ``response`` (nf, p, m).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from higs_cli.errors import InputError

MAX_FRD_BYTES = 256 * 1024 * 1024
MAX_POINTS = 2_000_000
MAX_PORTS = 64
_COL = re.compile(r"^G(?:(\d)(\d)|(\d+)_(\d+))_(re|im|mag|mag_db|phase_deg|phase_rad)$")


def header_unit(path: Path) -> str | None:
    """The frequency unit a CSV header names ('hz' for frequency_hz, 'rad/s' for frequency_rad_s),
    None when it names none (or the file is not a CSV)."""
    import stat

    if path.suffix.lower() != ".csv":
        return None
    try:
        if not stat.S_ISREG(path.stat().st_mode):
            return None  # read_frd refuses it with the reason
    except OSError:
        return None
    with path.open("r", encoding="utf-8", errors="replace") as fh:
        first = fh.readline(4096).split(",")[0].strip().lower()
    return {"frequency_hz": "hz", "frequency_rad_s": "rad/s"}.get(first)


def read_frd(path: Path, src: str) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(frequency, response)`` with response (nf, p, m) complex; validated."""
    field = "frd.file"
    from higs_cli.io.safe_paths import check_input

    if not os.path.lexists(path):
        raise InputError(src, field, f"data file {path} not found")
    check_input(path, src, field, max_bytes=MAX_FRD_BYTES, what="a regular data file")
    suffix = path.suffix.lower()
    if suffix == ".csv":
        freq, resp = _read_csv(path, src)
    elif suffix == ".npz":
        freq, resp = _read_npz(path, src)
    elif suffix == ".mat":
        freq, resp = _read_mat(path, src)
    else:
        raise InputError(src, field, f"expected a .csv, .npz or .mat file, got {path.name}")
    _check(freq, resp, src, path)
    return freq, resp


def _check(freq: np.ndarray, resp: np.ndarray, src: str, path: Path) -> None:
    field = f"frd.file ({path.name})"
    if freq.ndim != 1 or freq.size < 2:
        raise InputError(src, field, "expected at least 2 frequencies in a 1-D array")
    if resp.ndim != 3 or resp.shape[0] != freq.size:
        raise InputError(src, field, f"expected response of shape (nf, p, m) with nf={freq.size}, got {resp.shape}")
    if not np.all(np.isfinite(freq)) or not np.all(np.isfinite(resp)):
        raise InputError(src, field, "NaN or Inf in the data")
    if np.any(freq <= 0):
        raise InputError(src, field, "frequencies must be positive")
    if np.any(np.diff(freq) <= 0):
        k = int(np.argmax(np.diff(freq) <= 0))
        raise InputError(src, field, f"frequencies must be strictly increasing (row {k + 2}: {freq[k + 1]:g} after {freq[k]:g})")


def _read_csv(path: Path, src: str) -> tuple[np.ndarray, np.ndarray]:
    field = f"frd.file ({path.name})"
    with path.open("r", encoding="utf-8", errors="replace") as fh:
        header = fh.readline(1 << 20).strip()
    cols = [c.strip() for c in header.split(",")]
    if not cols or cols[0].lower() not in ("frequency", "freq", "frequency_hz", "frequency_rad_s"):
        raise InputError(src, field, "expected a header starting with 'frequency'")
    parsed: dict[tuple[int, int], dict[str, int]] = {}
    for k, c in enumerate(cols[1:], start=1):
        mt = _COL.match(c)
        if not mt:
            raise InputError(src, field, f"column {k + 1} '{c}': expected G<out><in>_re/_im, _mag/_mag_db with _phase_deg")
        i = int(mt.group(1) or mt.group(3))
        j = int(mt.group(2) or mt.group(4))
        if not (1 <= i <= MAX_PORTS and 1 <= j <= MAX_PORTS):
            raise InputError(src, field, f"column '{c}': channel index out of range 1..{MAX_PORTS}")
        parsed.setdefault((i, j), {})[mt.group(5)] = k
    if not parsed:
        raise InputError(src, field, "no response columns")
    p = max(i for i, _ in parsed)
    m = max(j for _, j in parsed)
    for i in range(1, p + 1):
        for j in range(1, m + 1):
            if (i, j) not in parsed:
                raise InputError(src, field, f"missing columns for G{i}{j}")
            kinds = set(parsed[(i, j)])
            if kinds not in ({"re", "im"}, {"mag", "phase_deg"}, {"mag_db", "phase_deg"},
                             {"mag", "phase_rad"}, {"mag_db", "phase_rad"}):
                raise InputError(src, field, f"G{i}{j}: expected _re/_im or _mag(_db)/_phase_deg columns, got {sorted(kinds)}")
    import warnings

    try:
        with warnings.catch_warnings():  # a header-only file: our error, not numpy's warning line
            warnings.simplefilter("ignore")
            raw = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, max_rows=MAX_POINTS + 1)
    except ValueError:
        raise InputError(src, field, f"non-numeric data: {_first_non_number(path, cols)}") from None
    if raw.size == 0:
        raise InputError(src, field, "no data rows after the header")
    if raw.shape[0] > MAX_POINTS:
        raise InputError(src, field, f"more than {MAX_POINTS} rows")
    if raw.shape[1] != len(cols):
        raise InputError(src, field, f"rows have {raw.shape[1]} values but the header names {len(cols)}")
    freq = raw[:, 0].copy()
    resp = np.empty((raw.shape[0], p, m), dtype=complex)
    for (i, j), kinds in parsed.items():
        if "re" in kinds:
            val = raw[:, kinds["re"]] + 1j * raw[:, kinds["im"]]
        else:
            mag = raw[:, kinds["mag"]] if "mag" in kinds else 10.0 ** (raw[:, kinds["mag_db"]] / 20.0)
            ph = np.deg2rad(raw[:, kinds["phase_deg"]]) if "phase_deg" in kinds else raw[:, kinds["phase_rad"]]
            val = mag * np.exp(1j * ph)
        resp[:, i - 1, j - 1] = val
    return freq, resp


def _first_non_number(path: Path, cols: list[str]) -> str:
    """Where a CSV that numpy could not read as numbers goes wrong, in our words (row, column)."""
    import csv

    with path.open("r", encoding="utf-8", errors="replace", newline="") as fh:
        for r, row in enumerate(csv.reader(fh), start=1):
            if r == 1 or not row:
                continue
            if r > MAX_POINTS + 1:
                break
            for c, cell in enumerate(row):
                try:
                    float(cell)
                except ValueError:
                    name = f" ({cols[c]})" if c < len(cols) else ""
                    return f"row {r}, column {c + 1}{name}: expected a number, got {cell.strip()[:40]!r}"
            if len(row) != len(cols):
                return f"row {r} has {len(row)} values but the header names {len(cols)}"
    return "expected a number in every column of every row after the header"


def _arrays_from(get, keys, src: str, path: Path) -> tuple[np.ndarray, np.ndarray]:
    field = f"frd.file ({path.name})"
    for k in ("frequency", "response"):
        if k not in keys:
            raise InputError(src, field, f"missing array '{k}' (expected 'frequency' (nf,) and 'response' (nf, p, m))")
    import scipy.sparse as sp

    # a MATLAB sparse vector reads as scipy.sparse: dense here (its size passed _check_inflated)
    freq, resp = (v.toarray() if sp.issparse(v) else np.asarray(v) for v in (get("frequency"), get("response")))
    if freq.dtype.kind not in "fiu" or resp.dtype.kind not in "fiuc":
        raise InputError(src, field, "expected numeric arrays")
    freq = freq.astype(float).reshape(-1) if freq.ndim == 2 and 1 in freq.shape else freq.astype(float)
    resp = resp.astype(complex)
    if resp.ndim == 1:
        resp = resp.reshape(-1, 1, 1)
    if resp.ndim != 3 or max(resp.shape[1:]) > MAX_PORTS or resp.shape[0] > MAX_POINTS:
        raise InputError(src, field, f"expected response of shape (nf, p, m), got {resp.shape}")
    return freq, resp


MAX_DECOMPRESSED_BYTES = 512 * 1024 * 1024  # arrays as stored, before any is built


def _check_inflated(total: int, src: str, path: Path) -> None:
    if total > MAX_DECOMPRESSED_BYTES:
        raise InputError(src, f"frd.file ({path.name})", f"arrays inflate to {total} bytes; at most "
                         f"{MAX_DECOMPRESSED_BYTES} expected")


def _read_npz(path: Path, src: str) -> tuple[np.ndarray, np.ndarray]:
    import zipfile

    try:
        with zipfile.ZipFile(path) as zf:  # sizes from the zip directory: nothing is inflated yet
            _check_inflated(sum(i.file_size for i in zf.infolist()), src, path)
    except InputError:
        raise
    except Exception as exc:
        raise InputError(src, f"frd.file ({path.name})", f"not a readable .npz file ({type(exc).__name__})") from None
    try:
        with np.load(path, allow_pickle=False) as z:
            return _arrays_from(z.__getitem__, z.files, src, path)
    except InputError:
        raise
    except Exception as exc:  # zipfile/pickle/format errors: all are bad input
        raise InputError(src, f"frd.file ({path.name})", f"not a readable .npz file ({type(exc).__name__})") from None


def _read_mat(path: Path, src: str) -> tuple[np.ndarray, np.ndarray]:
    from scipy.io import loadmat, whosmat

    try:
        entries = whosmat(str(path))
    except Exception as exc:
        raise InputError(src, f"frd.file ({path.name})", f"not a readable .mat file ({type(exc).__name__})") from None
    _check_inflated(sum(16 * int(np.prod(shape, dtype=float)) for _, shape, _ in entries), src, path)
    try:
        d = loadmat(str(path), variable_names=[n for n, _, _ in entries if n in ("frequency", "response")])
    except Exception as exc:
        raise InputError(src, f"frd.file ({path.name})", f"not a readable .mat file ({type(exc).__name__})") from None
    return _arrays_from(d.__getitem__, d.keys(), src, path)
