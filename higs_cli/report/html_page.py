"""The one page frame of every report: report.md rendered by markdown-it-py into report.html.

Every command's ``--report`` folder holds ``report.md`` and ``report.html``; the HTML is the
Markdown rendered (CommonMark with tables, raw HTML off so no name can inject markup) into one
frame with one style sheet, and each PNG the Markdown shows is embedded as a ``data:`` URI, so the
file stands alone.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path
from typing import Iterable, Sequence

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;
line-height:1.45;color:#1f2328}
h1{font-size:1.6em;border-bottom:1px solid #d0d7de;padding-bottom:.3em}
h2{font-size:1.25em;margin-top:1.6em}
table{border-collapse:collapse;margin:.8em 0;font-variant-numeric:tabular-nums}
td,th{border:1px solid #d0d7de;padding:3px 8px;vertical-align:top}
th{background:#f6f8fa;text-align:left}
code,pre{background:#f6f8fa;border-radius:4px;font-size:.92em}
code{padding:1px 4px}
pre{padding:.6em;overflow-x:auto}
img{max-width:100%;height:auto;display:block;margin:.6em 0}
""".strip()

_MD_SPECIAL = re.compile(r"([\\`*_\[\]<>#!|&])")  # inline markup, links, raw HTML, entities, cells
_MD_LEAD = re.compile(r"^(\s*)([-+=]|\d+[.)])")  # a list item or heading rule where a block starts


def md_text(text: object) -> str:
    r"""``text`` (a name from a file, a message) as Markdown that renders exactly as typed.

    The characters CommonMark reads as inline markup, links, raw HTML or entities are
    backslash-escaped (so are a leading list or rule marker), and control characters (a newline in
    a name) are shown as escapes, so the text stays on its line (a heading, a table cell) and a
    ``|`` stays inside its cell.

    Examples
    --------
    >>> md_text("a_b | *c* <b>")
    'a\\_b \\| \\*c\\* \\<b\\>'
    """
    from higs_cli.io.names import terminal_text

    escaped = _MD_SPECIAL.sub(r"\\\1", terminal_text(text))
    return _MD_LEAD.sub(lambda m: m.group(1) + m.group(2)[:-1] + "\\" + m.group(2)[-1], escaped)


def md_images(paths: Iterable[str | Path], captions: dict[str, str]) -> list[str]:
    """Markdown lines embedding each image ``paths`` names (by file name, beside report.md), captioned
    by ``captions[stem]`` or the stem itself."""
    lines: list[str] = []
    for p in map(Path, paths):
        lines += [f"![{captions.get(p.stem, p.stem)}]({p.name})", ""]
    return lines


def md_table(head: Sequence[str], rows: Iterable[Sequence[object]], align: str | None = None) -> list[str]:
    """A Markdown table; cells are Markdown already (escape names with :func:`md_text`).

    ``align``: one letter per column, ``l`` or ``r`` (default: first column left, the rest right).
    """
    align = align or "l" + "r" * (len(head) - 1)
    rule = ["---:" if a == "r" else "---" for a in align]
    out = ["| " + " | ".join(head) + " |", "| " + " | ".join(rule) + " |"]
    out += ["| " + " | ".join(str(c).replace("\n", " ") for c in r) + " |" for r in rows]
    return out


def md_matrix(name: str, M, digits: int = 6) -> list[str]:
    """A real matrix as a Markdown table: one row per matrix row, columns numbered from 1."""
    import numpy as np

    from higs_cli.numbers import num

    M = np.atleast_2d(np.asarray(M))
    head = [name] + [str(j + 1) for j in range(M.shape[1])]
    return md_table(head, ([str(i + 1)] + [num(float(v), digits) for v in row] for i, row in enumerate(M)),
                    "r" * len(head))


def _data_uri(path: Path) -> str:
    kind = {".png": "image/png", ".svg": "image/svg+xml", ".jpg": "image/jpeg", ".jpeg": "image/jpeg"}
    mime = kind.get(path.suffix.lower(), "application/octet-stream")
    return f"data:{mime};base64,{base64.b64encode(path.read_bytes()).decode('ascii')}"


def render_html(markdown: str, folder: str | Path) -> str:
    """The whole HTML document of a report's Markdown; images named relative to ``folder`` are embedded.

    Parameters
    ----------
    markdown : str
        The report text (CommonMark with pipe tables); its first heading is the page title.
    folder : str or Path
        The report folder: ``![caption](name.png)`` reads ``folder / name.png`` into the page.
    """
    from markdown_it import MarkdownIt

    md = MarkdownIt("commonmark", {"html": False}).enable("table")
    tokens = md.parse(markdown)
    title = "higs report"
    for k, tok in enumerate(tokens):
        if tok.type == "heading_open" and k + 1 < len(tokens):
            title = "".join(c.content for c in tokens[k + 1].children or () if c.type in ("text", "code_inline"))
            break
    for tok in tokens:
        for child in tok.children or ():
            src = child.attrGet("src") if child.type == "image" else None
            if isinstance(src, str) and not re.match(r"^[a-z]+:", src) and (Path(folder) / src).is_file():
                child.attrSet("src", _data_uri(Path(folder) / src))
    body = md.renderer.render(tokens, md.options, {})
    return (f"<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
            f"<title>{html.escape(title)}</title>\n<style>\n{CSS}\n</style>\n</head>\n<body>\n{body}</body>\n</html>\n")


def write_report_pages(folder: str | Path, markdown: str) -> list[Path]:
    """Write ``report.md`` and ``report.html`` (the same text, rendered) into ``folder``.

    Parameters
    ----------
    folder : str or Path
        The report folder; the PNGs the Markdown shows must already be there.
    markdown : str
        The report text (names escaped with :func:`md_text`).

    Returns
    -------
    list of Path
        The two files written.
    """
    from higs_cli.io.atomic import write_text

    folder = Path(folder)
    text = markdown if markdown.endswith("\n") else markdown + "\n"
    return [write_text(folder / "report.md", text), write_text(folder / "report.html", render_html(text, folder))]
