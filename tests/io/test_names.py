"""Issue 10, group 2: names from files are data, never paths, CSV structure or markup."""

from __future__ import annotations

import csv
import io
import subprocess
import sys

from hypothesis import given
from hypothesis import strategies as st

from higs_cli.io.names import csv_line, slug, terminal_text, unique_slugs
from tests.conftest import MEMS_FILE  # noqa: E402  (the installed package's bundled plant)

MEMS = MEMS_FILE
PAPER = MEMS.parents[1] / "configs" / "mems_2dof_paper.yaml"


@given(st.text(max_size=80))
def test_slug_is_a_safe_single_file_name(name):
    s = slug(name)
    assert s and "/" not in s and "\0" not in s and s not in (".", "..") and not s.startswith(".")
    assert all(c.isascii() and (c.isalnum() or c in "._-") for c in s)


def test_unique_slugs_differ_and_hostile_names_stay_inside():
    names = ["../../../X", "../../../X", "**", "/etc/passwd", "X"]
    out = unique_slugs(names)
    assert len(set(s.lower() for s in out)) == len(out)
    assert slug("**") == "unnamed" and all("/" not in s for s in out)


@given(st.lists(st.text(max_size=20), min_size=1, max_size=5))
def test_csv_line_round_trips_through_the_csv_module(cells):
    line = csv_line(cells)
    assert line.count("\n") == 1 and "\r" not in line  # one row, one line
    assert next(csv.reader(io.StringIO(line, newline=""))) == [terminal_text(c) for c in cells]


def test_terminal_text_escapes_control_characters():
    assert terminal_text("a\x1b[31mb\nc") == "a\\x1b[31mb\\nc"


# figure text as typed (no mathtext): tests/report/test_plain_names.py


def test_freq_report_with_hostile_output_names_writes_only_inside(tmp_path):
    text = MEMS.read_text().replace("name: mems_2dof", 'name: "$x$ **"', 1)
    text = text.replace("outputs: [x, y]", 'outputs: ["../../../X", "a,b\\n$y$"]')
    (tmp_path / "lib").mkdir()
    plant = tmp_path / "lib" / "p.yaml"
    plant.write_text(text)
    r = subprocess.run([sys.executable, "-m", "higs_cli", "freq", str(plant), "--controller", str(PAPER),
                        "--report", str(tmp_path / "lib" / "rep")], capture_output=True, text=True, timeout=300)
    assert r.returncode in (0, 1) and "Traceback" not in r.stderr, r.stderr
    inside = {p.relative_to(tmp_path) for p in tmp_path.rglob("*")}
    assert all(str(p).startswith("lib") for p in inside), inside
    assert not any((tmp_path / "lib" / "rep").glob("*/*"))  # flat folder, no sub-paths from names
