"""Tables that never drop a digit: rich tables on a terminal, plain aligned text otherwise.

rich fits a table into the console width by cutting cells with an ellipsis; piped into a file or
a CI log (80 columns by default) that loses numbers. :func:`print_table` folds cells on a
terminal (every character kept) and writes plain aligned columns when stdout is not a terminal.
"""

from __future__ import annotations

from typing import Any


def _plain(cell: Any) -> str:
    from rich.errors import MarkupError
    from rich.text import Text

    if isinstance(cell, Text):
        return cell.plain
    if isinstance(cell, str):
        try:
            return Text.from_markup(cell, emoji=False).plain  # as the consoles: ":smile:" stays text
        except MarkupError:
            return cell
    return str(cell)


def plain_table(table: Any) -> str:
    """A rich ``Table`` as plain text: title, header, rows; columns aligned, nothing cut."""
    cols = table.columns
    head = [_plain(c.header) for c in cols]
    cells = [[_plain(x) for x in c._cells] for c in cols]  # rich keeps the cells per column
    n_rows = max((len(c) for c in cells), default=0)
    rows = [[cells[j][i] if i < len(cells[j]) else "" for j in range(len(cols))] for i in range(n_rows)]
    widths = [max([len(head[j])] + [len(r[j]) for r in rows]) for j in range(len(cols))]

    def line(values: list[str]) -> str:
        out = []
        for j, v in enumerate(values):
            last = j == len(values) - 1
            if cols[j].justify == "right":
                out.append(v.rjust(widths[j]))
            else:
                out.append(v if last else v.ljust(widths[j]))
        return "  ".join(out).rstrip()

    text = []
    if table.title:
        text.append(_plain(table.title))
    if table.show_header:
        text.append(line(head))
        text.append("  ".join("-" * w for w in widths))
    text += [line(r) for r in rows]
    return "\n".join(text)


def print_table(console: Any, table: Any) -> None:
    """Print ``table`` on ``console`` without losing digits (see the module docstring)."""
    if console.quiet:
        return
    if console.is_terminal:
        for c in table.columns:
            c.overflow = "fold"
        console.print(table)
    else:
        console.file.write(plain_table(table) + "\n")
        console.file.flush()
