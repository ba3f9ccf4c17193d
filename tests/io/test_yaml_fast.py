"""Fast YAML loading (issue 15 item 5 / issue 10): the same data and printed precision as before.

Two independent references:
- the loader as it was before the fast path (copied below as ``_OldLoader``: a pure-Python
  SafeLoader whose numbers carry ``half_unit``), loading the same text;
- for each number token written by a test, its value from ``float`` (``+0.0`` for the YAML integer
  ``-0``) and its half-unit from :mod:`decimal` (``0.5 * 10.0 ** exponent`` of the last printed digit).
"""

from __future__ import annotations

import math
import re
from decimal import Decimal

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from higs_cli.errors import InputError
from higs_cli.io.files import load_plant
from higs_cli.io.yaml_fast import fast_load
from higs_cli.io.yaml_fields import _Loader, as_matrix, read_yaml
from higs_cli.io.yaml_rows import NumberRow
from tests.conftest import PLANTS


# ---------------------------------------------------------------- the old loader (test oracle)
class _Printed(float):
    half_unit: float


def _old_half_unit(text: str) -> float:
    t = text.strip().lower().lstrip("+-")
    mant, _, exp = t.partition("e")
    decimals = len(mant.split(".", 1)[1]) if "." in mant else 0
    e = int(exp) if exp else 0
    try:
        return 0.5 * 10.0 ** (e - decimals)
    except OverflowError:  # the one intended change: the old loader crashed here (e.g. 1e400)
        return math.inf


class _OldLoader(yaml.SafeLoader):
    pass


def _old_number(loader, node):
    text = loader.construct_scalar(node)
    if node.tag.endswith(":int"):
        base = yaml.SafeLoader.construct_yaml_int(loader, node)
        if isinstance(base, bool):
            return base
        value = _Printed(base)
    else:
        value = _Printed(yaml.SafeLoader.construct_yaml_float(loader, node))
    try:
        value.half_unit = _old_half_unit(str(text).replace("_", ""))
    except ValueError:
        value.half_unit = 0.0
    return value


_OldLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)
_OldLoader.add_constructor("tag:yaml.org,2002:float", _old_number)
_OldLoader.add_constructor("tag:yaml.org,2002:int", _old_number)


def _canon(obj, half=None):
    """A comparable form: numbers by their bits and half-unit (from the element or its NumberRow)."""
    if isinstance(obj, bool) or obj is None:
        return ("o", repr(obj))
    if isinstance(obj, float):
        return ("n", np.float64(obj).view(np.int64).item(), half if half is not None else getattr(obj, "half_unit", None))
    if isinstance(obj, str):
        return ("s", obj)
    if isinstance(obj, list):
        if isinstance(obj, NumberRow):
            return ("l", [_canon(v, float(h)) for v, h in zip(obj, obj.half)])
        return ("l", [_canon(v) for v in obj])
    if isinstance(obj, dict):
        return ("d", [(_canon(k), _canon(v)) for k, v in obj.items()])
    return ("o", type(obj).__name__, repr(obj))


def _old(text: str):
    return yaml.load(text, Loader=_OldLoader)  # noqa: S506 - a SafeLoader subclass


def _same_as_old(text: str, tmp_path, *, fast: bool | None = None):
    """read_yaml(text) equals the old loader's result; ``fast`` asserts which path served it."""
    path = tmp_path / "doc.yaml"
    path.write_text(text)
    try:
        expected = _old(text)
    except yaml.YAMLError as exc:
        with pytest.raises(InputError) as info:
            read_yaml(path)
        mark = exc.problem_mark
        if mark is not None:
            assert f"line {mark.line + 1}, column {mark.column + 1}" in str(info.value)
        return None
    got = read_yaml(path)
    assert _canon(got) == _canon(expected)
    if fast is not None:
        try:
            fast_load(text, _Loader)
            used = True
        except Exception:
            used = False
        assert used == fast
    return got


def _tokens_of(M: np.ndarray, fmt: str) -> list[list[str]]:
    if fmt == "repr":
        return [[repr(float(v)) for v in row] for row in M]
    if fmt == "int":
        return [[str(int(round(v * 1000))) for v in row] for row in M]
    return [[fmt % v for v in row] for row in M]


def _block(name: str, rows: list[list[str]], indent: str = "  ") -> str:
    return f"{name}:\n" + "".join(f"{indent}- [{', '.join(r)}]\n" for r in rows)


def _decimal_reference(token: str) -> tuple[float, float]:
    """Value and half-unit of one plain decimal token, independently of YAML."""
    d = Decimal(token)
    is_int = re.fullmatch(r"[-+]?[0-9]+", token) is not None
    value = float(token) + 0.0 if is_int else float(token)  # the YAML integer -0 is 0
    return value, 0.5 * 10.0 ** d.as_tuple().exponent


# ---------------------------------------------------------------- examples
FORMATS = ["repr", "%.6g", "%.3e", "%.12f", "%+.4E", "int"]


@pytest.mark.parametrize("fmt", FORMATS)
def test_random_matrices_in_every_format_match_old_loader_and_decimal(fmt, tmp_path):
    rng = np.random.default_rng(len(fmt))
    M = rng.normal(size=(7, 5)) * 10.0 ** rng.integers(-8, 8, size=(7, 5))
    M[0, 0], M[1, 1] = 0.0, -0.0
    toks = _tokens_of(M, fmt)
    text = "name: m\n" + _block("A", toks) + "B: [" + ", ".join("[" + ", ".join(r) + "]" for r in toks) + "]\n"
    got = _same_as_old(text, tmp_path, fast=True)
    for key in ("A", "B"):
        vals, half = as_matrix(got[key], "f", key, max_rows=100, max_cols=100)
        for i, row in enumerate(toks):
            for j, t in enumerate(row):
                v, h = _decimal_reference(t)
                assert np.float64(vals[i, j]).view(np.int64) == np.float64(v).view(np.int64), t
                assert half[i, j] == h, t


@pytest.mark.parametrize("text", [
    "a:\n- [-0, +0, -0.0, 0.0, 1., +1.5, 1e5, 1E+05, 1.5e-3, 01.5, 01e2, 12345678901234567890]\n",
    "a: [[1, 2], [3, 4]]\nb: {c: [5.5, 6.25]}\n",
    "a:\n  b:\n    - [1.5, 2.5]   \n    - [3.5,\n       4.5]\n    - [5, 6]\n  c: 1\n",
    "a:\n- [1, 2]\n# a comment between rows\n- [3, 4]  # and after one\n",
    "a: &r [1.25, 2.5]\nb: *r\n",
    "a: &s\n  - [1, 2]\n  - [3, 4]\nb: *s\n",
    "- - [1, 2]\n  - [3, 4]\n- - [5, 6]\n",
    "a:\r\n- [1.5, 2.5]\r\n- [3, 4]\r\n",
    "a:\n- [1, 2]\n- x\n- [3, 4]\n",
    "? [1, 2]\n: v\n",
    "- - 1.5\n  - -0\n- - 2\n  - 3.25e-7\nb: 1\n",
    "x:\n  - - 1\n    - 2\n  # c\n  - - 3\n    - 4\ny: 2\n",
])
def test_layouts_match_old_loader(text, tmp_path):
    _same_as_old(text, tmp_path)


@pytest.mark.parametrize("text", [
    'a: "[1, 2]"\nb: [3, 4]\n',                  # a row inside a quoted string
    "a: |\n  - [1, 2]\n  - [3, 4]\nb: [5]\n",     # inside a block scalar
    "a: see [1, 2] here\nb: [3]\n",               # inside plain text
    "# [1, 2]\na: [3]\n",                         # inside a comment
    "a: [1,\t2]\nb: [1]\n",                       # a tab (PyYAML refuses it, libyaml would not)
    "a: [0x1e5, 010, 1_000, .5, -.5, .inf, 1e12345, 09]\nb: [1]\n",  # not plain decimals
    "a: [1, 2,]\nb: [1]\n",                       # trailing comma
    "a: [1 2]\nb: [1]\n",                         # one plain scalar '1 2'
    "%TAG ! tag:example.com,2000:\n---\na: [1, 2]\n",
    "a: {[1, 2]: x}\n",                           # unhashable key: the old error
    "a: [1, 2]: x\n",
    "<<: [1, 2]\n",
    "a: [1, 2] junk\n",
    "a:\n  - [1, 2]\n  - [3, 4]\n bad: 1\n",
    "a: [1, 2]\n\tb: 3\n",
    "a: [[1, 2]\n",
    "a:\n- - 1\n  - 2\n  - x\n",                # block rows: the row goes on with text
    "a:\n- - 1\n  - 2\n    more\n",             # the last scalar goes on
    "a:\n- - 1\n  - 2\n\n  - 3\n",              # after a blank line the row goes on
    "a:\n- - 1\n  - 2\n# c\n  - 3\n",           # after a comment the row goes on
    "a: |\n  - - 1\n    - 2\nb: 1\n",          # inside a block scalar
    "a: [\n- - 1\n  - 2]\n",                    # block entries inside a flow sequence
])
def test_traps_match_old_loader_or_its_error(text, tmp_path):
    _same_as_old(text, tmp_path)


def test_a_row_inside_a_block_scalar_is_left_as_text_and_the_others_stay_fast(tmp_path):
    got = _same_as_old("a: |\n  - [1, 2]\n  - [3, 4]\nb:\n- [5, 6.5]\n", tmp_path, fast=True)
    assert got["a"] == "- [1, 2]\n- [3, 4]\n" and isinstance(got["b"][0], NumberRow)


def test_fast_path_is_taken_for_written_plants_and_matrices_are_identical(tmp_path):
    from higs_cli.lti.models import random_collocated_modal

    ss = random_collocated_modal(np.random.default_rng(3), 6, 2)
    data = {"name": "p", "state_space": {k: [[float(v) for v in r] for r in M]
                                         for k, M in (("A", ss.A), ("B", ss.B), ("C", ss.C), ("D", ss.D))},
            "precision": "auto"}
    for flow in (None, True, False):  # the project's writers use default_flow_style=None
        text = yaml.safe_dump(data, sort_keys=False, default_flow_style=flow, width=60)
        _same_as_old(text, tmp_path, fast=True)
        path = tmp_path / "p.yaml"
        path.write_text(text)
        plant = load_plant(path)
        old = _old(text)["state_space"]
        for key, M, dM in (("A", plant.ss.A, plant.precision.dA), ("C", plant.ss.C, plant.precision.dC)):
            assert np.array_equal(M, np.array(old[key], dtype=float))
            assert np.array_equal(dM, np.array([[v.half_unit for v in r] for r in old[key]]))


def test_rows_analysed_in_small_chunks_give_the_same_result(tmp_path, monkeypatch):
    import higs_cli.io.yaml_rows as rows_mod

    rng = np.random.default_rng(5)
    toks = _tokens_of(rng.normal(size=(9, 7)), "repr")
    toks[4][2] = "0x10"  # one row for the old path, in the middle of a chunk
    text = _block("A", toks) + _block("B", _tokens_of(rng.normal(size=(3, 2)), "%.3e"))
    monkeypatch.setattr(rows_mod, "CHUNK_CHARS", 50)
    _same_as_old(text, tmp_path, fast=True)


def test_every_bundled_plant_loads_as_before():
    for path in sorted(PLANTS.glob("*.yaml")):
        text = path.read_text()
        assert _canon(read_yaml(path)) == _canon(_old(text)), path.name


def test_nesting_limit_is_the_same_for_bulk_rows(tmp_path):
    for depth in (30, 31, 32, 33):
        text = "[" * depth + "1.5" + "]" * depth + "\n"
        path = tmp_path / "d.yaml"
        path.write_text(text)
        old_ok = depth <= 32  # the number sits at depth `depth`; at most 32 levels are accepted
        if old_ok:
            assert _canon(read_yaml(path)) == _canon(_old(text))
        else:
            with pytest.raises(InputError, match="nesting too deep"):
                read_yaml(path)


def test_non_finite_entry_in_a_bulk_row_keeps_the_error_message(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("name: p\nstate_space:\n  A: [[1.0, 1e400]]\n  B: [[1]]\n  C: [[1]]\n")
    with pytest.raises(InputError) as info:
        load_plant(path)
    assert "state_space.A[0][1]" in str(info.value) and "finite" in str(info.value)


def test_number_past_the_float_range_is_one_error_not_a_traceback(tmp_path):
    path = tmp_path / "p.yaml"
    for big in ("9" * 400, "1" * 5000):
        path.write_text(f"name: p\nstate_space:\n  A: [[{big}]]\n  B: [[1]]\n  C: [[1]]\n")
        with pytest.raises(InputError, match="integer too large"):
            load_plant(path)
    path.write_text("a: [0e400, 1.0]\n")  # its last digit's place is past the float range
    row = read_yaml(path)["a"]
    assert row[0] == 0.0 and math.isinf(row.half[0]) and row.half[1] == 0.05


# ---------------------------------------------------------------- properties
_token = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.floats(-1e6, 1e6).map(lambda v: "%.6g" % v),
    st.floats(allow_nan=False, allow_infinity=False).map(lambda v: "%.3e" % v),
    st.integers(-10**20, 10**20).map(str),
    st.sampled_from(["-0", "+0", "0", "-0.0", "1.", "+2.50", "1e5", "1E-7", "007.5", "3e+0012",
                     "0x1f", "010", "1_0", ".5", "-.5", ".inf", "-.nan", "1e12345", "2:30", "x", "'1'"]),
)
_sep = st.sampled_from([", ", ",", " , ", ",\n    ", ",  "])


@st.composite
def _documents(draw):
    lines = []
    for k in range(draw(st.integers(1, 4))):
        nrow, ncol = draw(st.integers(1, 4)), draw(st.integers(1, 5))
        rows = [[draw(_token) for _ in range(ncol)] for _ in range(nrow)]
        style = draw(st.sampled_from(["block", "flow", "indentless", "nested", "blockrows"]))
        sep = draw(_sep)
        flows = ["[" + sep.join(r) + "]" for r in rows]
        if style == "blockrows":  # yaml.safe_dump's default: "- - a" then "  - b"
            tail = draw(st.sampled_from(["", "  ", "\n# c", "\n\n", "\n    - 7", "\n      more", "\n  - 8"]))
            lines.append(f"m{k}:\n" + "\n".join("- - " + "\n  - ".join(r) for r in rows) + tail)
        elif style == "flow":
            lines.append(f"m{k}: [" + ", ".join(flows) + "]")
        elif style == "nested":
            lines.append(f"m{k}:\n  inner:\n" + "\n".join(f"    - {f}" for f in flows))
        else:
            pad = "  " if style == "block" else ""
            lines.append(f"m{k}:\n" + "\n".join(f"{pad}- {f}" for f in flows))
        if draw(st.booleans()):
            lines.append(draw(st.sampled_from(["# [1, 2]", f"t{k}: 'a [1, 2] b'", f"u{k}: see [3, 4]",
                                               f"v{k}: |\n  - [5, 6]", f"w{k}: [1,2]  # c", ""])))
    return "\n".join(lines) + "\n"


@settings(max_examples=150)
@given(_documents())
def test_generated_documents_match_old_loader(tmp_path_factory, text):
    _same_as_old(text, tmp_path_factory.mktemp("h"))
