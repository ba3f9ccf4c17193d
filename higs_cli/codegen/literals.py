"""C literals that read back as exactly the same number.

``double``: 17 significant digits always round-trip an IEEE binary64 value; ``float``: 9 digits
round-trip a binary32 value, written with an ``f`` suffix so the compiler does not read (and round)
a double first. Non-finite values have no C literal without ``<math.h>``; callers keep them out.
"""

from __future__ import annotations

import math

import numpy as np

REALS = ("double", "float")


def c_double(x: float) -> str:
    """``x`` as a C ``double`` literal that converts back to the same binary64 value."""
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"x: expected a finite number, got {x!r}")
    s = f"{x:.17g}"
    if "e" not in s and "." not in s:
        s += ".0"
    assert float(s) == x and math.copysign(1.0, float(s)) == math.copysign(1.0, x)
    return s


def c_float(x: float) -> str:
    """``x`` rounded to binary32, as a C ``float`` literal (9 digits, ``f`` suffix) of that value."""
    v = np.float32(x)
    if not np.isfinite(v):
        raise ValueError(f"x: expected a number within float range, got {x!r}")
    s = f"{float(v):.9g}"
    if "e" not in s and "." not in s:
        s += ".0"
    assert np.float32(s) == v and math.copysign(1.0, float(s)) == math.copysign(1.0, float(v))
    return s + "f"


def c_real(x: float, real: str) -> str:
    """``x`` as a literal of the C type ``real`` (``"double"`` or ``"float"``)."""
    if real == "double":
        return c_double(x)
    if real == "float":
        return c_float(x)
    raise ValueError(f"real: expected one of {', '.join(REALS)}, got {real!r}")


def c_array(values, real: str, per_line: int = 4, indent: str = "    ") -> str:
    """Initializer ``{a, b, ...}`` of a 1-D array (nested braces for 2-D), exact literals."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 1:
        items = [c_real(v, real) for v in arr]
        if len(items) <= per_line:
            return "{" + ", ".join(items) + "}"
        rows = [", ".join(items[i:i + per_line]) for i in range(0, len(items), per_line)]
        return "{\n" + ",\n".join(indent + "    " + r for r in rows) + "\n" + indent + "}"
    if arr.ndim == 2:
        rows = [indent + "    " + c_array(r, real, per_line=max(per_line, arr.shape[1]), indent="") for r in arr]
        return "{\n" + ",\n".join(rows) + "\n" + indent + "}"
    raise ValueError(f"values: expected a 1-D or 2-D array, got {arr.ndim} dimensions")
