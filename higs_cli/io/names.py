"""Names from files are data, never paths or markup.

A plant, channel or output name comes from a user's file and can hold anything: ``../../X``,
``**``, ``/etc/passwd``, ``$x^2$``, a comma, a newline, a terminal escape sequence. These helpers
turn such a name into a safe file-name part (:func:`slug`, :func:`unique_slugs`), a CSV row
(:func:`csv_line`) and terminal text with its control characters escaped (:func:`terminal_text`).
Figures show names as typed through :func:`higs_cli.report.figures.plain_text`; the console escapes
rich markup on top (:func:`higs_cli.cli.markup.markup_text`).
"""

from __future__ import annotations

import re
import unicodedata
from typing import Iterable, Sequence

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
MAX_SLUG = 64


def slug(name: object, fallback: str = "unnamed") -> str:
    """A file-name part made of ``[A-Za-z0-9._-]`` only, never ``.``/``..``, never empty.

    Parameters
    ----------
    name : object
        Any name (converted with ``str``).
    fallback : str
        Used when nothing safe is left (``**`` -> ``unnamed``).
    """
    text = unicodedata.normalize("NFKD", str(name)).encode("ascii", "ignore").decode("ascii")
    text = _UNSAFE.sub("_", text).strip("._-")[:MAX_SLUG].strip("._-")
    return text or fallback


def unique_slugs(names: Iterable[object], fallback: str = "unnamed") -> list[str]:
    """:func:`slug` of each name, made unique (case-insensitively) by ``_2``, ``_3``, ... suffixes."""
    out: list[str] = []
    used: set[str] = set()
    for n in names:
        base = slug(n, fallback)
        cand, k = base, 2
        while cand.lower() in used:
            cand, k = f"{base}_{k}", k + 1
        used.add(cand.lower())
        out.append(cand)
    return out


def csv_line(cells: Sequence[object]) -> str:
    """One CSV row: quoted by the csv module (a comma or quote in a name stays in its cell), control
    characters (newline, carriage return) escaped as in :func:`terminal_text`, so a row is one line."""
    import csv
    import io

    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(["" if c is None else terminal_text(c) for c in cells])
    return buf.getvalue()


def terminal_text(text: object) -> str:
    """Control characters (escape sequences, newlines, NUL, ...) shown as ``\\x1b``-style escapes."""
    s = str(text)
    if s.isprintable():
        return s
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in s)


def comment_text(text: object) -> str:
    """A name inside a generated C ``/* ... */`` comment: one line, and ``*/`` cannot end the comment."""
    return terminal_text(text).replace("*/", "* /")
