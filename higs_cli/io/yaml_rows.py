"""Rows of plain decimal numbers parsed in bulk: values and printed precision, as PyYAML reads them.

The numeric core of :mod:`higs_cli.io.yaml_fast`. A token is accepted only if YAML 1.1 (with the
e-notation resolver of :mod:`higs_cli.io.yaml_fields`) reads it as a plain decimal int or float:
``[-+]?D+(.D*)?([eE][-+]?D{1,4})?`` with blanks only around it; an integer (no point, no exponent)
has no leading zero (YAML 1.1 octal) and at most MAX_INT_DIGITS digits. The grammar is checked
with numpy over the characters (classes, which class may follow which, counts), values come from
:func:`float` (what PyYAML calls), and the printed precision is ``0.5 * 10.0 ** (e - decimals)``
from the digits, the formula of the one-by-one path.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

# character classes of a row's text, and which may follow which inside one number
_BLANK, _SIGN, _DIGIT, _DOT, _EXP, _COMMA = range(6)
_CLASS = np.full(256, -1, dtype=np.int8)
_CLASS[[32, 10, 13]] = _BLANK
_CLASS[[43, 45]] = _SIGN
_CLASS[48:58] = _DIGIT
_CLASS[46] = _DOT
_CLASS[[69, 101]] = _EXP
_CLASS[44] = _COMMA
_FOLLOWS = np.zeros((6, 6), dtype=bool)
for _a, _b in ((_SIGN, _DIGIT), (_DIGIT, _DIGIT), (_DIGIT, _DOT), (_DIGIT, _EXP), (_DOT, _DIGIT),
               (_DOT, _EXP), (_EXP, _SIGN), (_EXP, _DIGIT)):
    _FOLLOWS[_a, _b] = True
MAX_EXP_DIGITS = 4
MAX_INT_DIGITS = 308  # float(int(text)) is finite and equals float(text)


def half_unit_of_exponent(k: int) -> float:
    """Half a unit of the decimal place ``10**k`` (``inf`` past the float range)."""
    try:
        return 0.5 * 10.0 ** k
    except OverflowError:  # e.g. 0e400: the value is 0 or inf, its last printed digit is off the scale
        return math.inf


class NumberRow(list):
    """A row of numbers read by the fast path: a list of plain floats plus the same data as arrays.

    ``values`` holds the numbers and ``half`` the half-unit of each one's last printed digit
    (float64, read-only; what ``PrintedFloat.half_unit`` holds for a number read one by one).
    :func:`higs_cli.io.yaml_fields.as_matrix` builds matrices and precisions from them.
    """

    __slots__ = ("values", "half")


def _position(mask: np.ndarray, tok: np.ndarray, n: int) -> np.ndarray:
    """Where a character flagged by ``mask`` sits in each token (the last one), -1 if none."""
    out = np.full(n, -1, dtype=np.int64)
    at = np.flatnonzero(mask)
    out[tok[at]] = at
    return out


def _exponents(buf: np.ndarray, cls: np.ndarray, e_at: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The integer after each 'e' and its number of digits (sign optional)."""
    nxt = np.minimum(e_at + 1, buf.size - 1)
    first = e_at + 1 + (cls[nxt] == _SIGN)
    ndig = end - first
    val = np.zeros(e_at.size, dtype=np.int64)
    for j in range(MAX_EXP_DIGITS):
        c = buf[np.minimum(first + j, buf.size - 1)].astype(np.int64) - 48
        val = np.where(j < ndig, val * 10 + c, val)
    return np.where(buf[nxt] == 45, -val, val), ndig


def _tokens(joined: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per comma-separated token of ``joined``: valid, exponent of its last digit's place, integer.

    Valid means YAML 1.1 (with the e-notation resolver) reads it as a plain decimal int or float:
    ``[-+]?D+(.D*)?([eE][-+]?D{1,4})?`` with blanks only around it, and an integer (no point, no
    exponent) has no leading zero (YAML 1.1 octal) and at most MAX_INT_DIGITS digits. The place is
    ``e - decimals`` as the one-by-one path computes it from the text.
    """
    buf = np.frombuffer(joined.encode("ascii"), dtype=np.uint8)
    n = joined.count(",") + 1
    cls = _CLASS[buf]
    tok = np.cumsum(cls == _COMMA, dtype=np.int32)  # token index of each character
    pos = np.flatnonzero((cls != _BLANK) & (cls != _COMMA))
    c, t = cls[pos], tok[pos]
    count = np.bincount(t, minlength=n)
    ok = count > 0
    if not pos.size:
        return ok, np.zeros(n, dtype=np.int64), ok
    group = np.flatnonzero(t[1:] != t[:-1]) + 1  # t is sorted: where each token's characters begin
    fi, li = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)  # first/last index into pos
    fi[t[np.r_[0, group]]] = np.r_[0, group]
    li[t[np.r_[group - 1, pos.size - 1]]] = np.r_[group - 1, pos.size - 1]
    start, end = pos[fi], pos[li] + 1
    ok &= (end - start) == count  # no blank inside a number
    ok &= ((c[fi] == _SIGN) | (c[fi] == _DIGIT)) & ((c[li] == _DIGIT) | (c[li] == _DOT))
    pair_bad = (t[1:] == t[:-1]) & ~_FOLLOWS[c[:-1], c[1:]]
    ok[t[1:][pair_bad]] = False
    ok &= (np.bincount(t[c == _DOT], minlength=n) <= 1) & (np.bincount(t[c == _EXP], minlength=n) <= 1)
    dot, e_pos = _position(cls == _DOT, tok, n), _position(cls == _EXP, tok, n)
    has_dot, has_e = dot >= 0, e_pos >= 0
    ok &= ~(has_dot & has_e) | (dot < e_pos)
    exp = np.zeros(n, dtype=np.int64)
    exp[has_e], ndig = _exponents(buf, cls, e_pos[has_e], end[has_e])
    ok[has_e] &= ndig <= MAX_EXP_DIGITS
    is_int = ~has_dot & ~has_e
    lead = start + (c[fi] == _SIGN)  # first digit
    digits = end - lead
    ok &= ~is_int | ((digits <= MAX_INT_DIGITS) & ((buf[np.minimum(lead, buf.size - 1)] != 48) | (digits == 1)))
    decimals = np.where(has_dot, np.where(has_e, e_pos, end) - dot - 1, 0)
    return ok, exp - decimals, is_int


def _bulk(tokens: list[str], place: np.ndarray, is_int: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Values and half-units of valid tokens (``place``: exponent of each last digit's place)."""
    values = np.array(list(map(float, tokens)), dtype=float)  # float() ignores the blanks around
    uniq, inverse = np.unique(place, return_inverse=True)
    half = np.array([half_unit_of_exponent(int(k)) for k in uniq])[inverse.ravel()]
    values[is_int & (values == 0.0)] = 0.0  # YAML 1.1 reads "-0" as the integer 0, float("-0") is -0.0
    return values, half


CHUNK_CHARS = 1 << 20  # rows are analysed about a megabyte at a time: bounded temporary arrays


def parse_rows(bodies: list[str]) -> tuple[list[int], list[NumberRow]]:
    """The bodies (comma lists) that are rows of plain decimal numbers: their indices and the rows.

    Parameters
    ----------
    bodies : list of str
        Candidate rows, each the text between the brackets (numbers, commas, blanks).

    Returns
    -------
    kept : list of int
        Indices of the bodies whose every token is a plain decimal number.
    rows : list of NumberRow
        Those rows, in order.
    """
    kept: list[int] = []
    rows: list[NumberRow] = []
    first = 0
    while first < len(bodies):
        last, size = first, 0
        while last < len(bodies) and (last == first or size + len(bodies[last]) <= CHUNK_CHARS):
            size += len(bodies[last]) + 1
            last += 1
        k, r = _rows_chunk(bodies[first:last])
        kept.extend(first + i for i in k)
        rows.extend(r)
        first = last
    return kept, rows


def _rows_chunk(bodies: list[str]) -> tuple[list[int], list[NumberRow]]:
    joined = ",".join(bodies)
    ok, place, is_int = _tokens(joined)
    counts = np.array([b.count(",") + 1 for b in bodies])
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    row_ok = np.logical_and.reduceat(ok, starts)
    keep = np.repeat(row_ok, counts)
    tokens = list(itertools.compress(joined.split(","), keep.tolist()))
    del joined, ok
    values, half = _bulk(tokens, place[keep], is_int[keep])
    values.setflags(write=False)
    half.setflags(write=False)
    rows: list[NumberRow] = []
    start = 0
    for c in counts[row_ok].tolist():
        row = NumberRow(values[start:start + c].tolist())
        row.values, row.half = values[start:start + c], half[start:start + c]
        rows.append(row)
        start += c
    return np.flatnonzero(row_ok).tolist(), rows
