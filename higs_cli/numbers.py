"""Numbers formatted to the digits that mean something (shared by tables, reports and plots).

Rules: no digit beyond what the value's precision supports; a value below the round-off level of
its own scale prints as ``0`` (with the level when asked), never as ``5.231e-61`` or a subnormal;
integers print as integers; counts agree with their noun (``1 error``, ``2 errors``).
"""

from __future__ import annotations

import math
from typing import Any

EPS = 2.220446049250313e-16


def num(x: Any, digits: int = 4) -> str:
    """``x`` with ``digits`` significant digits (``-`` for None/NaN, integers exact).

    Examples
    --------
    >>> num(4.6337890625, 3), num(5e-05), num(None), num(12.0), num(float("inf"))
    ('4.63', '5e-05', '-', '12', 'inf')
    """
    if x is None:
        return "-"
    if isinstance(x, bool):
        return str(x)
    if isinstance(x, int):
        return str(x)
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    if math.isnan(v):
        return "-"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if v == 0.0 or abs(v) < 1e-300:  # subnormal numbers carry no information here
        return "0"
    if v == round(v) and abs(v) < 1e15:
        return str(int(round(v)))
    if 1.0 <= abs(v) < 1e6:  # fixed notation, `digits` significant digits but never fewer than the integer part
        decimals = max(0, digits - int(math.floor(math.log10(abs(v)))) - 1)
        text = f"{v:.{decimals}f}"
        return text.rstrip("0").rstrip(".") if "." in text else text
    text = f"{v:.{digits}g}"
    if "e" in text:  # 5.000e-05 -> 5e-05, 1.20e+03 -> 1.2e+03
        mant, exp = text.split("e")
        mant = mant.rstrip("0").rstrip(".") if "." in mant else mant
        text = f"{mant}e{exp}"
    return text


def vs_scale(x: Any, scale: float, digits: int = 4, rel: float = 1e3 * EPS, show_level: bool = False) -> str:
    """``x`` next to a magnitude ``scale``: ``0`` when ``|x| <= rel * scale`` (round-off of that scale).

    ``show_level`` appends the round-off level: ``0 (round-off 2e-13)``.
    """
    if x is None:
        return "-"
    v = float(x)
    level = rel * abs(float(scale))
    if math.isfinite(v) and abs(v) <= level:
        return f"0 (round-off {num(level, 1)})" if show_level else "0"
    return num(v, digits)


def vector(values: Any, digits: int = 4) -> str:
    """``[a, b]`` with each entry through :func:`num` (never numpy's ``[5.e-05]``)."""
    return "[" + ", ".join(num(v, digits) for v in list(values)) + "]"


def plural(n: int, noun: str, plural_form: str | None = None) -> str:
    """``1 error``, ``2 errors``, ``0 errors``."""
    return f"{n} {noun if n == 1 else (plural_form or noun + 's')}"


def fixed(x: Any, decimals: int) -> str:
    """A fixed number of decimals (for columns of comparable values: band edges, dB)."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{float(x):.{decimals}f}"
