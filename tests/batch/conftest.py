"""Fixtures for the batch tests: a small copy of the plant library plus broken files."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from batch_helpers import BAD_YAML, NOT_A_PLANT, copy_plants  # noqa: E402


@pytest.fixture()
def small_lib(tmp_path: Path) -> Path:
    """Five library plants in tmp/lib (sorted names) and nothing else."""
    lib = tmp_path / "lib"
    copy_plants(lib)
    return lib


@pytest.fixture()
def lib_with_bad(small_lib: Path) -> Path:
    (small_lib / "zz_bad_syntax.yaml").write_text(BAD_YAML)
    (small_lib / "zz_controller.yaml").write_text(NOT_A_PLANT)
    return small_lib
