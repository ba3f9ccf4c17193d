"""Issue 10, group 3/4: inputs are what they claim (regular files, byte limits before reading)."""

from __future__ import annotations

import os
import warnings

import numpy as np
import pytest

from higs_cli.errors import InputError
from higs_cli.io.files import load_plant

FRD_PLANT = "name: p\nfrd: {file: data.%s}\n"


def _no_open(monkeypatch, path):
    """Fail the test if anything opens ``path`` (it must be refused from its status alone)."""
    real_open, real_os_open = open, os.open

    def guard(fn):
        def wrapped(p, *a, **k):
            assert str(p) != str(path), f"{path} was opened"
            return fn(p, *a, **k)
        return wrapped

    monkeypatch.setattr("builtins.open", guard(real_open))
    monkeypatch.setattr(os, "open", guard(real_os_open))


def test_dev_zero_as_plant_is_refused_without_reading(monkeypatch):
    _no_open(monkeypatch, "/dev/zero")
    with pytest.raises(InputError) as info:
        load_plant("/dev/zero")
    assert "character device" in str(info.value) and "\n" not in str(info.value)


def test_fifo_plant_and_folder_are_refused(tmp_path, monkeypatch):
    fifo = tmp_path / "plant.yaml"
    os.mkfifo(fifo)
    _no_open(monkeypatch, fifo)  # opening a FIFO without a writer would block forever
    with pytest.raises(InputError, match="FIFO"):
        load_plant(fifo)
    with pytest.raises(InputError, match="directory"):
        load_plant(tmp_path)


@pytest.mark.parametrize("ext", ["csv", "npz", "mat"])
def test_fifo_frd_file_is_refused(tmp_path, monkeypatch, ext):
    os.mkfifo(tmp_path / f"data.{ext}")
    (tmp_path / "p.yaml").write_text(FRD_PLANT % ext)
    _no_open(monkeypatch, tmp_path / f"data.{ext}")
    with pytest.raises(InputError, match="FIFO"):
        load_plant(tmp_path / "p.yaml")


def test_header_only_frd_csv_is_one_error_and_no_warning(tmp_path):
    (tmp_path / "data.csv").write_text("frequency_hz,G11_re,G11_im\n")
    (tmp_path / "p.yaml").write_text(FRD_PLANT % "csv")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's "input contained no data" would fail here
        with pytest.raises(InputError, match="no data rows"):
            load_plant(tmp_path / "p.yaml")


def test_npz_inflated_size_is_checked_before_arrays_are_built(tmp_path, monkeypatch):
    import higs_cli.io.frd_files as frd_files

    np.savez_compressed(tmp_path / "data.npz", frequency=np.array([1.0, 2.0]),
                        response=np.zeros((50_000, 1, 1), complex))
    assert (tmp_path / "data.npz").stat().st_size < 100_000  # zeros compress well: a small "bomb"
    (tmp_path / "p.yaml").write_text(FRD_PLANT % "npz")
    monkeypatch.setattr(frd_files, "MAX_DECOMPRESSED_BYTES", 100_000)

    def no_load(*a, **k):
        raise AssertionError("np.load called before the size check")

    monkeypatch.setattr(np, "load", no_load)
    with pytest.raises(InputError, match="inflate to"):
        load_plant(tmp_path / "p.yaml")


def test_input_csv_reader_stops_at_the_row_limit(tmp_path, monkeypatch):
    import higs_cli.io.scenario_files as sf

    p = tmp_path / "w.csv"
    p.write_text("t,w1\n" + "".join(f"{i * 1e-3},0\n" for i in range(1000)))
    monkeypatch.setattr(sf, "MAX_ROWS", 10)
    with pytest.raises(InputError, match="at most 10 rows"):
        sf.read_input_csv(p, 1)
    os.mkfifo(tmp_path / "f.csv")
    with pytest.raises(InputError, match="FIFO"):
        sf.read_input_csv(tmp_path / "f.csv", 1)
