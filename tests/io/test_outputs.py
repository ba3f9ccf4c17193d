"""Issue 10, group 1/5: outputs never destroy inputs or special files; OSError is one line."""

from __future__ import annotations

import os
import stat
import subprocess
import sys

import pytest

from higs_cli.errors import InputError
from higs_cli.io.atomic import write_bytes, write_text
from higs_cli.io.safe_paths import check_output, report_folder
from tests.conftest import MEMS_FILE  # noqa: E402  (the installed package's bundled plant)

MEMS = MEMS_FILE


def higs(*args, cwd):
    return subprocess.run([sys.executable, "-m", "higs_cli", *args], capture_output=True, text=True, cwd=cwd, timeout=300)


def test_full_disk_is_one_input_error():
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    with pytest.raises(InputError, match="No space left") as info:
        write_text("/dev/full", "x" * 10)
    assert "\n" not in str(info.value)
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)  # written through, never replaced


def test_character_device_is_written_through_not_replaced():
    write_text("/dev/null", "hello")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_fifo_without_reader_is_refused_and_kept(tmp_path):
    fifo = tmp_path / "out.json"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="cannot write"):
        write_text(fifo, "{}")  # non-blocking open: no reader -> ENXIO at once, no hang
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_folder_and_empty_names_are_refused(tmp_path):
    with pytest.raises(InputError, match="directory"):
        write_text(tmp_path, "x")
    with pytest.raises(InputError, match="empty"):
        check_output("", [])


def test_missing_parent_under_a_file_is_one_error(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(InputError, match="cannot write"):
        write_bytes(tmp_path / "f" / "out.json", b"{}")


def test_output_that_is_an_input_is_refused_by_path_and_by_inode(tmp_path):
    a = tmp_path / "p.yaml"
    a.write_text("x")
    with pytest.raises(InputError, match="also an input"):
        check_output(tmp_path / "." / "p.yaml", [a])
    os.link(a, tmp_path / "hard.yaml")
    with pytest.raises(InputError, match="also an input"):
        check_output(tmp_path / "hard.yaml", [a])
    check_output(tmp_path / "other.yaml", [a])  # a different file passes


def test_report_folder_is_renamed_at_the_end_or_removed(tmp_path):
    with pytest.raises(RuntimeError):
        with report_folder(tmp_path / "rep") as d:
            (d / "report.md").write_text("half")
            raise RuntimeError("crash mid-report")
    assert not (tmp_path / "rep").exists() and list(tmp_path.iterdir()) == []
    with report_folder(tmp_path / "rep") as d:
        (d / "report.md").write_text("done")
    assert (tmp_path / "rep" / "report.md").read_text() == "done"
    (tmp_path / "rep" / "keep.txt").write_text("old")
    with pytest.raises(RuntimeError):
        with report_folder(tmp_path / "rep") as d:
            (d / "new.png").write_text("half")
            raise RuntimeError("crash")
    assert sorted(p.name for p in (tmp_path / "rep").iterdir()) == ["keep.txt", "report.md"]
    with pytest.raises(InputError, match="expected a folder"):
        with report_folder(tmp_path / "rep" / "keep.txt"):
            pass


def test_design_refuses_to_overwrite_its_plant(tmp_path):
    p = tmp_path / "p.yaml"
    p.write_bytes(MEMS.read_bytes())
    before = p.read_bytes()
    for args in (["-o", "p.yaml"], ["--json", "p.yaml"], ["--report", "p.yaml"], ["--json", str(tmp_path)]):
        r = higs("design", "p.yaml", *args, cwd=tmp_path)
        assert r.returncode == 2, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr, r.stderr
    assert p.read_bytes() == before


def test_df_plot_of_unknown_image_type_is_refused_before_any_output(tmp_path):
    """`df --plot x.xyz`: one line, exit 2, and nothing computed or printed first."""
    r = higs("df", "--k-h", "1", "--omega-h", "10", "--freq-hz", "1,2", "--plot", "x.xyz", cwd=tmp_path)
    assert r.returncode == 2 and r.stdout == "" and r.stderr.count("\n") == 1
    assert ".xyz" in r.stderr and ".png" in r.stderr and not (tmp_path / "x.xyz").exists()
