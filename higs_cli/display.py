"""One readable ``repr`` and notebook HTML for every result type (a mixin, no numerics).

A class that mixes in :class:`Display` (and is a dataclass with ``repr=False``, so that the
generated ``__repr__`` does not replace this one) is shown through its ``_summary()``: by default
the top level of its ``to_dict()``, with long text cut, arrays and lists shown by their size.
"""

from __future__ import annotations

import html
from typing import Any

MAX_TEXT = 90
MAX_ITEMS = 16


def _short(value: Any) -> str:
    """A one-line, bounded description of one value."""
    import numpy as np

    if isinstance(value, np.ndarray):
        if value.size <= 4 and value.ndim <= 1:
            return repr(value.tolist())
        return f"<array {'x'.join(str(s) for s in value.shape) or 'scalar'}>"
    if isinstance(value, str):
        text = value if len(value) <= MAX_TEXT else value[:MAX_TEXT - 3] + "..."
        return repr(text)
    if isinstance(value, (list, tuple)):
        if len(value) <= 4 and all(isinstance(v, (int, float, str, bool)) or v is None for v in value):
            return repr(list(value))
        return f"<{len(value)} items>"
    if isinstance(value, dict):
        return f"<{len(value)} entries>"
    if isinstance(value, float):
        return f"{value:.6g}"
    if hasattr(value, "to_dict"):
        return f"<{type(value).__name__}>"
    text = repr(value)
    return text if len(text) <= MAX_TEXT else text[:MAX_TEXT - 3] + "..."


class Display:
    """Mixin: ``__repr__`` and ``_repr_html_`` from ``_summary()`` (default: ``to_dict()``)."""

    def _summary(self) -> dict[str, Any]:
        return dict(self.to_dict())  # type: ignore[attr-defined]

    def _rows(self) -> list[tuple[str, str]]:
        items = list(self._summary().items())
        rows = [(str(k), _short(v)) for k, v in items[:MAX_ITEMS]]
        if len(items) > MAX_ITEMS:
            rows.append(("...", f"{len(items) - MAX_ITEMS} more in to_dict()"))
        return rows

    def __repr__(self) -> str:
        body = ",\n".join(f"    {k}={v}" for k, v in self._rows())
        return f"{type(self).__name__}(\n{body}\n)"

    def _repr_html_(self) -> str:
        rows = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th>"
                       f"<td style='text-align:left'>{html.escape(v)}</td></tr>" for k, v in self._rows())
        return f"<table><caption>{html.escape(type(self).__name__)}</caption>{rows}</table>"
