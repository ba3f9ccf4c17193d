"""Every figure the tool draws is made, laid out and saved here.

Names from files (plant, channel, output, controller, FRD source) reach titles, labels, legends
and annotations; matplotlib would read a ``$`` pair in them as mathtext (markup from user text, a
parse error on ``$\\frac{1}$``, a hang on some inputs). :func:`plain_text` turns math parsing off on
every such text, and :func:`save_figure` applies it before the figure is first drawn. Figures use
constrained layout, which runs when the figure is drawn (inside :func:`save_figure`), so no text is
rendered before it is plain.
"""

from __future__ import annotations

import io
import os
import textwrap
from pathlib import Path
from typing import Any


def pyplot():
    """matplotlib.pyplot on the Agg backend (files only, no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def subplots(*args: Any, **kwargs: Any):
    """``plt.subplots`` with constrained layout: titles and labels are never cut or overlapped."""
    kwargs.setdefault("layout", "constrained")
    return pyplot().subplots(*args, **kwargs)


def wrapped(text: str, width_in: float, fontsize: float) -> str:
    """``text`` broken into lines that fit ``width_in`` inches at ``fontsize`` points.

    Constrained layout makes room for a title but never shortens it; a long plant name in the title
    of a one-column figure would be cut at both edges. About 0.55 em per character (DejaVu Sans).
    """
    chars = max(20, int(width_in * 72.0 / (0.55 * fontsize)))
    lines = [w for line in text.split("\n")
             for w in (textwrap.wrap(line, chars, break_long_words=True, break_on_hyphens=False) or [""])]
    return "\n".join(lines)


def suptitle(fig: Any, text: str, fontsize: float = 10) -> None:
    """A figure title wrapped to the figure's width."""
    fig.suptitle(wrapped(text, fig.get_figwidth() * 0.95, fontsize), fontsize=fontsize)


def title(ax: Any, text: str, fontsize: float = 10) -> None:
    """An axes title wrapped to the axes' width."""
    fig = ax.get_figure()
    pos = ax.get_position()
    ax.set_title(wrapped(text, fig.get_figwidth() * pos.width, fontsize), fontsize=fontsize)


def symlog_ticks(ax, lin: float, top: float) -> None:
    """Major ticks 0, +-10^k at most ~6 per side, none within one decade of 0 (labels never overlap)."""
    import numpy as np
    from matplotlib.ticker import FixedLocator, NullLocator

    lo_e = int(np.floor(np.log10(lin))) + 1
    hi_e = int(np.ceil(np.log10(max(top, lin * 10))))
    step = max(1, int(np.ceil((hi_e - lo_e + 1) / 6)))
    exps = list(range(hi_e, lo_e - 1, -step))
    ax.yaxis.set_major_locator(FixedLocator([0.0] + [10.0 ** e for e in exps] + [-(10.0 ** e) for e in exps]))
    ax.yaxis.set_minor_locator(NullLocator())


def plain_text(fig: Any) -> None:
    """Make every text of ``fig`` that may hold a name plain text: no mathtext, no TeX.

    Titles, axis labels, legend entries and titles, colorbar labels, annotations and figure texts
    get ``parse_math=False`` (control characters other than newline shown escaped); tick labels made by the axis formatters keep their own mathtext (the
    log axes' ``10^k``), and tick labels given as fixed strings (names) have their ``$`` escaped.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        Changed in place; call it before the figure is first drawn (:func:`save_figure` does).
    """
    from matplotlib.text import Text
    from matplotlib.ticker import FixedFormatter

    from higs_cli.io.names import terminal_text

    formatter_text = set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            formatter_text.add(axis.offsetText)
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                formatter_text.update((tick.label1, tick.label2))
            for fmt in (axis.get_major_formatter(), axis.get_minor_formatter()):
                if isinstance(fmt, FixedFormatter):
                    fmt.seq = [str(s).replace("$", r"\$") for s in fmt.seq]
    for t in fig.findobj(Text):
        if t not in formatter_text:
            t.set_parse_math(False)
            t.set_usetex(False)
            s = t.get_text()
            if not s.replace("\n", "").isprintable():  # ESC, NUL, CR from a name: shown escaped
                t.set_text("\n".join(terminal_text(line) for line in s.split("\n")))


def save_figure(fig: Any, path: str | os.PathLike, **kwargs: Any) -> Path:
    """Save ``fig`` atomically (rendered to memory, then renamed) after :func:`plain_text`, and close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure; closed afterwards, also on error.
    path : str or os.PathLike
        The image file; its suffix picks the format (``.png`` when there is none).
    **kwargs
        Passed to ``Figure.savefig`` (``dpi``).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    higs_cli.errors.InputError
        ``path`` names a format matplotlib cannot write, or the file cannot be written.
    """
    from higs_cli.io.atomic import write_bytes

    try:
        plain_text(fig)
        fmt = Path(path).suffix.lstrip(".") or "png"
        kinds = fig.canvas.get_supported_filetypes()
        if fmt.lower() not in kinds:
            from higs_cli.errors import InputError

            raise InputError(str(path), "", f"cannot write a .{fmt} image; expected one of "
                             f"{', '.join('.' + k for k in sorted(kinds))}")
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, **kwargs)
        return write_bytes(path, buf.getvalue())
    finally:
        pyplot().close(fig)


def image_suffixes() -> tuple[str, ...]:
    """File types matplotlib can write here (imports matplotlib: call it only when a plot is asked for)."""
    pyplot()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    return tuple(sorted(FigureCanvasAgg(Figure()).get_supported_filetypes()))
