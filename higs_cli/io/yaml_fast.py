"""Fast path of :func:`higs_cli.io.yaml_fields.read_yaml`: rows of numbers parsed in bulk, same result.

PyYAML in pure Python spends tens of microseconds per number, so a plant of a few hundred states
took seconds to load. Here every flow-sequence row of plain decimal numbers (``[-0.5, 1.25e3, 0]``)
is found with one regular expression, checked and parsed in bulk (numpy over the characters for
the grammar and the printed precision, :func:`float` for the values), and replaced by a placeholder
node whose tag is random for each load (a file cannot forge it). Consecutive ``- [row]`` lines of
one block sequence share one placeholder, spliced back into the sequence after loading. Rows in the
block style ``yaml.safe_dump`` writes by default (``- - 1.5`` then ``  - 2.5`` lines) are taken
too, when the next significant line shows that the row ends there. The rest of the document is
loaded by the same pure-Python safe loader as before.

Why the result is the old loader's: a row is used only if its placeholder was constructed exactly
once, as a plain tagged node with exactly its own index, where the row stood; a row inside a
quoted or block scalar, a comment or plain text leaves its placeholder unconstructed, and the load
is repeated once without such rows. Any other doubt raises, and the caller then loads the original
text the old way, so error messages always come from the old loader.

Only tokens whose YAML 1.1 meaning is a plain decimal int or float are taken (``-?d+``,
``d+.d*``, ``d+e+-d``, ``d+.d*e+-d``, optional sign; no ``_``, no leading-zero integers (octal in
YAML 1.1), no hex, sexagesimal, ``.inf``/``.nan`` or leading-dot forms); a row with anything else
is left to the old path. Elements of a bulk row are plain floats; their printed precision is the
row's ``half`` array (see :class:`NumberRow`).
"""

from __future__ import annotations

import re
import secrets
from typing import Any, NamedTuple

import yaml

from higs_cli.io.yaml_rows import NumberRow, parse_rows

# Candidate rows: '[' characters of numbers, commas and blanks ']' (one fast scan); which of them
# are rows of plain decimal numbers is decided by yaml_rows.parse_rows, where the '[' stands by
# _starts_node.
_ROW = re.compile(r"\[([-+0-9.eE, \r\n]+)\]")
# Block-style rows as yaml.safe_dump writes a matrix by default: "I- - num" then "I  - num" lines.
_BLOCK_ROW = re.compile(r"^( *)- (- [-+0-9.eE]+ *(?:\n\1  - [-+0-9.eE]+ *)*)$", re.M)


class _NotFast(Exception):
    """The fast result cannot be trusted: the caller loads the original text the old way."""


def _starts_node(text: str, at: int) -> bool:
    """The '[' at ``at`` follows a line start, '- ', ': ', '[' or ',' (where a flow sequence can start)."""
    k = at
    while k and text[k - 1] == " ":
        k -= 1
    return k == 0 or text[k - 1] in "-:[,\n"


class _Cand(NamedTuple):
    """A candidate row: its text span, its numbers as a comma list, block style or flow."""

    start: int
    end: int
    body: str
    block: bool


def _flow_rows(text: str) -> list[_Cand]:
    return [_Cand(m.start(), m.end(), m.group(1), False) for m in _ROW.finditer(text) if _starts_node(text, m.start())]


def _block_rows(text: str) -> list[_Cand]:
    """Block-style rows (the inner sequence of "I- - num / I  - num" lines) that end where the row ends.

    The next line that is not blank or a comment must be indented at most as far as the outer dash
    (otherwise the inner sequence or its last scalar goes on, and the row is left to the old path).
    """
    out = []
    for m in _BLOCK_ROW.finditer(text):
        if _row_ends(text, m.end() + 1, len(m.group(1))):
            out.append(_Cand(m.start(2), m.end(2), m.group(2).replace("- ", "").replace("\n", ","), True))
    return out


def _row_ends(text: str, at: int, indent: int) -> bool:
    """The first line from ``at`` on that is neither blank nor a comment is indented <= ``indent``."""
    while at < len(text):
        stop = text.find("\n", at)
        line = text[at:len(text) if stop < 0 else stop]
        content = line.lstrip(" ")
        if content and not content.startswith("#"):
            return len(line) - len(content) <= indent
        if stop < 0:
            break
        at = stop + 1
    return True


def _line_entry(text: str, m: _Cand) -> str | None:
    """The indentation if the row is a whole line ``<spaces>- [row]``, else None."""
    if m.block:
        return None
    line_start = text.rfind("\n", 0, m.start) + 1
    head = text[line_start:m.start]
    if not head.endswith("- ") or head[:-2].strip(" ") or head[:-2] != " " * (len(head) - 2):
        return None
    tail_end = text.find("\n", m.end)
    tail = text[m.end:len(text) if tail_end < 0 else tail_end]
    return head[:-2] if not tail.strip(" ") else None


class _Run:
    """Placeholder result for consecutive ``- [row]`` lines: spliced into its sequence after loading."""

    __hash__ = None  # type: ignore[assignment]  # as a mapping key it must fail like a list

    def __init__(self, rows: list[NumberRow]) -> None:
        self.rows = rows


def _plan(text: str, matches: list[_Cand]) -> list[tuple[int, int, list[int]]]:
    """Spans (start, end, row indices) to replace: runs of ``- [row]`` lines, or single rows."""
    spans: list[tuple[int, int, list[int]]] = []
    prev_indent, prev_end = None, -1
    for i, m in enumerate(matches):
        indent = _line_entry(text, m)
        line_start = m.start - len(indent) - 2 if indent is not None else -1
        if (indent is not None and indent == prev_indent and spans and len(spans[-1][2]) >= 1
                and text.find("\n", prev_end) + 1 == line_start and text.find("\n", prev_end) >= 0):
            spans[-1] = (spans[-1][0], m.end, spans[-1][2] + [i])  # same sequence, next line
        else:
            spans.append((m.start, m.end, [i]))
        prev_indent, prev_end = indent, m.end
    return spans


def _splice(obj: Any, found: list[int], seen: set[int]) -> None:
    """Replace every _Run in a list by its rows (in place); count each run found."""
    if isinstance(obj, NumberRow) or id(obj) in seen:
        return
    if isinstance(obj, dict):
        seen.add(id(obj))
        for v in obj.values():
            _splice(v, found, seen)
    elif isinstance(obj, list):
        seen.add(id(obj))
        if any(type(v) is _Run for v in obj):
            out: list[Any] = []
            for v in obj:
                if type(v) is _Run:
                    found.append(id(v))
                    out.extend(v.rows)
                else:
                    out.append(v)
            obj[:] = out
        for v in obj:
            _splice(v, found, seen)


def fast_load(text: str, loader: type[yaml.SafeLoader]) -> Any:
    """``yaml.load(text, Loader=loader)`` with number rows parsed in bulk; raises on any doubt.

    Parameters
    ----------
    text : str
        The YAML document.
    loader : type
        The safe loader of the old path (a ``yaml.SafeLoader`` subclass); it loads the rest.

    Returns
    -------
    object
        The loaded document, equal to what ``loader`` gives for ``text``.

    Raises
    ------
    Exception
        Whatever goes wrong (including that a row was not where a node starts): the caller must
        then load ``text`` with ``loader`` itself.
    """
    matches = sorted(_flow_rows(text) + _block_rows(text))
    if not matches:
        raise _NotFast("no rows")
    kept, rows = parse_rows([m.body for m in matches])
    matches = [matches[i] for i in kept]
    if not matches:
        raise _NotFast("no rows of plain numbers")

    for _attempt_no in range(2):  # a row that sat inside text or a comment: once more without it
        data, unused = _substitute_and_load(text, matches, rows, loader)
        if not unused:
            return data
        matches = [m for i, m in enumerate(matches) if i not in unused]
        rows = [r for i, r in enumerate(rows) if i not in unused]
        if not matches:
            break
    raise _NotFast("rows inside text or comments")


def _substitute_and_load(text: str, matches: list[_Cand], rows: list[NumberRow],
                         loader: type[yaml.SafeLoader]) -> tuple[Any, set[int]]:
    """Load ``text`` with the rows replaced by placeholders; also the rows whose placeholder was unused.

    A run of "- [row]" lines keeps its first line "- <tag> k"; the others are cut (spliced back
    after loading). A single row becomes "<tag> k" where it stood.
    """
    spans = _plan(text, matches)
    tag = "!h" + secrets.token_hex(4)
    pieces, pos = [], 0
    for k, (a, b, _idx) in enumerate(spans):
        pieces.append(text[pos:a])
        pieces.append(f"{tag} {k}")
        pos = b
    pieces.append(text[pos:])
    used = bytearray(len(spans))
    runs: dict[int, int] = {}

    def construct(ldr: yaml.SafeLoader, node: yaml.Node) -> Any:
        if not isinstance(node, yaml.ScalarNode) or node.style is not None:
            raise _NotFast("placeholder is not a plain scalar")
        key = node.value
        if not key.isdigit() or str(int(key)) != key or int(key) >= len(spans) or used[int(key)]:
            raise _NotFast("placeholder altered")
        k = int(key)
        used[k] = 1
        idx = spans[k][2]
        if len(idx) == 1:
            return rows[idx[0]]
        run = _Run([rows[i] for i in idx])
        runs[id(run)] = k
        return run

    fast_loader = type("_FastLoader", (loader,), {})
    fast_loader.add_constructor(tag, construct)
    data = yaml.load("".join(pieces), Loader=fast_loader)  # noqa: S506 - a SafeLoader subclass
    unused = {i for k, span in enumerate(spans) if not used[k] for i in span[2]}
    if unused:
        return None, unused
    found: list[int] = []
    _splice(data, found, set())
    if sorted(found) != sorted(runs):  # every run sat in a sequence, once
        raise _NotFast("a run of rows was not a sequence's entries")
    return data, set()
