"""YAML reading (safe loading, printed precision kept) and field validators with one-line errors.

The building blocks of :mod:`higs_cli.io.files`: every problem raises
:class:`higs_cli.errors.InputError` naming the file, the field and what was expected.
"""

from __future__ import annotations

import difflib
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from higs_cli.errors import InputError
from higs_cli.io.yaml_fast import fast_load
from higs_cli.io.yaml_rows import NumberRow, half_unit_of_exponent
from higs_cli.plant import Implementation

MAX_FILE_BYTES = 32 * 1024 * 1024
MAX_NESTING = 32
MAX_PORTS = 64
IMPL_KEYS = ("sample_rate_hz", "delay_samples", "output_limit")


# ---------------------------------------------------------------- YAML with printed decimals
class PrintedFloat(float):
    """A float that remembers the half-unit of its last printed decimal (for precision: auto)."""

    half_unit: float


def _half_unit(text: str) -> float:
    t = text.strip().lower().lstrip("+-")
    mant, _, exp = t.partition("e")
    decimals = len(mant.split(".", 1)[1]) if "." in mant else 0
    e = int(exp) if exp else 0
    return half_unit_of_exponent(e - decimals)


class _Loader(yaml.SafeLoader):
    """SafeLoader whose numbers carry their printed precision; nothing else is added."""


def _construct_number(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> Any:
    text = loader.construct_scalar(node)
    if node.tag.endswith(":int"):
        try:  # an integer past the float range (or Python's 4300-digit limit) is one error line
            base = yaml.SafeLoader.construct_yaml_int(loader, node)
            if isinstance(base, bool):
                return base
            value = PrintedFloat(base)
        except (ValueError, OverflowError):
            raise yaml.constructor.ConstructorError(
                None, None, "integer too large (at most 308 digits expected)", node.start_mark) from None
    else:
        value = PrintedFloat(yaml.SafeLoader.construct_yaml_float(loader, node))
    try:
        value.half_unit = _half_unit(str(text).replace("_", ""))
    except ValueError:
        value.half_unit = 0.0
    return value


# YAML 1.1 reads "1.5e3" as text; engineers write it as a number (as YAML 1.2 does)
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)
_Loader.add_constructor("tag:yaml.org,2002:float", _construct_number)
_Loader.add_constructor("tag:yaml.org,2002:int", _construct_number)


def read_yaml(path: str | os.PathLike) -> Any:
    """Read a YAML file safely; every failure is an :class:`InputError`."""
    from higs_cli.io.safe_paths import read_input_bytes

    src = str(path)
    p = Path(path)
    if not os.path.lexists(p):
        raise InputError(src, "", "file not found")
    # regular files only (a FIFO blocks, /dev/zero never ends), size checked before reading
    raw = read_input_bytes(p, src, "", max_bytes=MAX_FILE_BYTES, what="a YAML file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(src, "", "expected UTF-8 text (is this a binary file?)") from None
    try:
        data = fast_load(text, _Loader)  # same result; rows of numbers parsed in bulk
    except Exception:  # not applicable or in doubt: the old path decides, with its error messages
        data = _load_plain(text, src)
    _check_depth(data, src)
    return data


def _load_plain(text: str, src: str) -> Any:
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "YAML"
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise InputError(src, where, f"invalid YAML syntax ({problem})") from None
    except RecursionError:
        raise InputError(src, "", f"nesting too deep (at most {MAX_NESTING} levels expected)") from None


def _check_depth(obj: Any, src: str, depth: int = 0, seen: set[int] | None = None) -> None:
    # Containers shared through YAML aliases are visited once, so an alias "bomb" costs nothing.
    if depth > MAX_NESTING:
        raise InputError(src, "", f"nesting too deep (at most {MAX_NESTING} levels expected)")
    if not isinstance(obj, (dict, list)):
        return
    seen = set() if seen is None else seen
    if id(obj) in seen:
        return
    seen.add(id(obj))
    if isinstance(obj, NumberRow):  # numbers only: one level below this one
        if obj and depth + 1 > MAX_NESTING:
            raise InputError(src, "", f"nesting too deep (at most {MAX_NESTING} levels expected)")
        return
    for v in (obj.values() if isinstance(obj, dict) else obj):
        _check_depth(v, src, depth + 1, seen)


# ---------------------------------------------------------------- field validators
def check_keys(mapping: dict, allowed: tuple[str, ...], src: str, where: str) -> None:
    for key in mapping:
        if not isinstance(key, str) or key not in allowed:
            same_case = [a for a in allowed if a.lower() == str(key).lower()]
            hint = same_case or difflib.get_close_matches(str(key), allowed, n=1, cutoff=0.6)
            field = f"{where}.{key}" if where else str(key)
            msg = f"unknown key (did you mean '{hint[0]}'?)" if hint else \
                f"unknown key; expected one of: {', '.join(allowed)}"
            raise InputError(src, field, msg)


def require_mapping(obj: Any, src: str, where: str) -> dict:
    if not isinstance(obj, dict):
        raise InputError(src, where or "top level", f"expected a mapping, got {describe_value(obj)}")
    return obj


def describe_value(obj: Any) -> str:
    """A short description of a value for an error message."""
    if obj is None:
        return "nothing (empty)"
    if isinstance(obj, bool):
        return "a boolean"
    if isinstance(obj, (int, float)):
        return f"the number {float(obj):g}"
    if isinstance(obj, str):
        return f"the text {obj[:30]!r}"
    if isinstance(obj, list):
        return f"a list of {len(obj)}"
    if isinstance(obj, dict):
        return "a mapping"
    return type(obj).__name__


def as_number(obj: Any, src: str, where: str, *, minimum: float | None = None,
              strict_min: bool = False) -> float:
    if isinstance(obj, bool) or not isinstance(obj, (int, float)):
        raise InputError(src, where, f"expected a number, got {describe_value(obj)}")
    x = float(obj)
    if not math.isfinite(x):
        raise InputError(src, where, f"expected a finite number, got {x}")
    if minimum is not None and (x < minimum or (strict_min and x == minimum)):
        rel = ">" if strict_min else ">="
        raise InputError(src, where, f"expected a number {rel} {minimum:g}, got {x:g}")
    return x


def as_matrix(obj: Any, src: str, where: str, *, max_rows: int, max_cols: int) -> tuple[np.ndarray, np.ndarray]:
    """A list of equal-length lists of finite numbers -> (values, half_units)."""
    if not isinstance(obj, list):
        raise InputError(src, where, f"expected a matrix (a list of rows), got {describe_value(obj)}")
    if len(obj) == 0:
        raise InputError(src, where, "expected a non-empty matrix")
    if len(obj) > max_rows:
        raise InputError(src, where, f"{len(obj)} rows; at most {max_rows} expected")
    first = obj[0]
    if not isinstance(first, list):
        raise InputError(src, f"{where}[0]", f"expected a row (a list of numbers), got {describe_value(first)}")
    ncol = len(first)
    if ncol == 0 or ncol > max_cols:
        raise InputError(src, f"{where}[0]", f"row has {ncol} entries; 1 to {max_cols} expected")
    if all(type(row) is NumberRow and len(row) == ncol == row.values.size for row in obj):
        vals = np.vstack([row.values for row in obj])  # rows parsed in bulk by the loader
        if np.isfinite(vals).all():
            return vals, np.vstack([row.half for row in obj])
    vals = np.empty((len(obj), ncol))
    half = np.zeros((len(obj), ncol))
    for i, row in enumerate(obj):
        if not isinstance(row, list):
            raise InputError(src, f"{where}[{i}]", f"expected a row (a list of numbers), got {describe_value(row)}")
        if len(row) != ncol:
            raise InputError(src, f"{where}[{i}]", f"ragged matrix: row has {len(row)} entries, row 0 has {ncol}")
        for j, v in enumerate(row):
            vals[i, j] = as_number(v, src, f"{where}[{i}][{j}]")
            half[i, j] = getattr(v, "half_unit", 0.0)
        if type(row) is NumberRow:  # its elements are plain floats; the loader kept their precision
            half[i] = row.half
    return vals, half


def as_names(obj: Any, count: int, src: str, where: str) -> tuple[str, ...]:
    if not isinstance(obj, list) or not all(isinstance(s, str) and s for s in obj):
        raise InputError(src, where, f"expected a list of {count} channel names, got {describe_value(obj)}")
    if len(obj) != count:
        raise InputError(src, where, f"expected {count} names (one per channel), got {len(obj)}")
    if len(set(obj)) != len(obj):
        raise InputError(src, where, "channel names must be distinct")
    return tuple(obj)


def parse_implementation(obj: Any, src: str, where: str = "implementation") -> Implementation:
    m = require_mapping(obj, src, where)
    check_keys(m, IMPL_KEYS, src, where)
    fs = m.get("sample_rate_hz")
    fs_val = None if fs is None else as_number(fs, src, f"{where}.sample_rate_hz", minimum=0, strict_min=True)
    if fs_val is not None and fs_val > 1e9:
        raise InputError(src, f"{where}.sample_rate_hz", f"expected at most 1e9 Hz, got {fs_val:g}")
    delay = m.get("delay_samples")
    d = None if delay is None else as_number(delay, src, f"{where}.delay_samples", minimum=0)
    if d is not None and (d != int(d) or d > 1000):
        raise InputError(src, f"{where}.delay_samples", f"expected a whole number of samples 0..1000, got {d:g}")
    lim = m.get("output_limit")
    limit: tuple[float, ...] | None
    if lim is None:
        limit = None
    elif isinstance(lim, list):
        if not 1 <= len(lim) <= MAX_PORTS:
            raise InputError(src, f"{where}.output_limit", "expected a number or a list, one per channel")
        limit = tuple(as_number(v, src, f"{where}.output_limit[{i}]", minimum=0, strict_min=True)
                      for i, v in enumerate(lim))
    else:
        limit = (as_number(lim, src, f"{where}.output_limit", minimum=0, strict_min=True),)
    return Implementation(sample_rate_hz=fs_val, delay_samples=None if d is None else int(d), output_limit=limit)


# the largest matrix entry accepted: squared norms of n x n matrices with such entries (n <= higs_cli.io.files.MAX_STATES)
# stay finite in double precision (1e300 * 4e6 < 1.8e308); beyond it the analysis overflows
MAX_ENTRY = 1e150
def check_entries(arr: np.ndarray, src: str, field: str) -> None:
    """Refuse a matrix with an entry beyond :data:`MAX_ENTRY` in magnitude (InputError naming ``field``)."""
    big = float(np.max(np.abs(arr), initial=0.0))
    if big > MAX_ENTRY:
        raise InputError(src, field, f"expected entries of magnitude at most {MAX_ENTRY:g} (larger ones overflow "
                         f"double precision in the analysis; rescale the units), got {big:.3g}")
