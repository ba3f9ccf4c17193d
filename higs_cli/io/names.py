"""Names from files are data, never paths or markup.

A plant, channel or output name comes from a user's file and can hold anything: ``../../X``,
``**``, ``/etc/passwd``, ``$x^2$``, a comma, a newline, a terminal escape sequence. These helpers
turn such a name into a safe file-name part (:func:`slug`, :func:`unique_slugs`), a CSV row
(:func:`csv_line`), matplotlib text shown as typed (:func:`plot_text`) and terminal text with
its control characters escaped (:func:`terminal_text`; the console escapes rich markup on top,
:func:`higs_cli.cli.markup.markup_text`).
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


def plot_text(text: object) -> str:
    """Text for matplotlib that is shown as typed: ``$`` is escaped, so no mathtext is parsed."""
    return terminal_text(text).replace("\\", "\\\\").replace("$", r"\$")


def terminal_text(text: object) -> str:
    """Control characters (escape sequences, newlines, NUL, ...) shown as ``\\x1b``-style escapes."""
    s = str(text)
    if s.isprintable():
        return s
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in s)


def comment_text(text: object) -> str:
    """A name inside a generated C ``/* ... */`` comment: one line, and ``*/`` cannot end the comment."""
    return terminal_text(text).replace("*/", "* /")


_DOLLAR = re.compile(r"(?<!\\)\$")


def _plain(text: str) -> str:
    return _DOLLAR.sub(r"\\$", terminal_text(text))


def escape_figure_text(fig: object) -> None:
    """Make every title, label, legend entry and free text of a matplotlib figure plain text.

    Names from files reach plot titles and legends; a ``$`` pair would be parsed as mathtext
    (markup from user strings, or a crash on bad math). Tick labels (the formatter's own mathtext
    for log axes) are left alone. Called by :func:`higs_cli.io.atomic.save_figure` on every figure.
    """
    texts = list(getattr(fig, "texts", ()))
    texts += [t for t in (getattr(fig, "_suptitle", None), getattr(fig, "_supxlabel", None),
                          getattr(fig, "_supylabel", None)) if t is not None]
    legends = list(getattr(fig, "legends", ()))
    for ax in getattr(fig, "axes", ()):
        texts += [ax.title, getattr(ax, "_left_title", None), getattr(ax, "_right_title", None),
                  ax.xaxis.label, ax.yaxis.label, *ax.texts]
        if ax.get_legend() is not None:
            legends.append(ax.get_legend())
    for leg in legends:
        texts += [*leg.get_texts(), leg.get_title()]
    for t in texts:
        if t is None:
            continue
        s = t.get_text()
        if s and ("$" in s or not s.isprintable()):
            t.set_text(_plain(s))
