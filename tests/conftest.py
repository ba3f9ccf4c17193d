"""Shared fixtures: the bundled MEMS plant and the paper's controller."""

from __future__ import annotations

from pathlib import Path

import pytest

from higs.data import configs_dir, plants_dir

ROOT = Path(__file__).resolve().parents[1]  # the repository (tests, benchmarks); the package is installed
PLANTS = plants_dir()    # bundled data, read from the installed package
CONFIGS = configs_dir()
MEMS_FILE = PLANTS / "mems_2dof.yaml"
PAPER_CTRL_FILE = CONFIGS / "mems_2dof_paper.yaml"


@pytest.fixture(scope="session")
def mems_plant():
    from higs.io.files import load_plant

    return load_plant(MEMS_FILE)


@pytest.fixture(scope="session")
def paper_controller():
    from higs.io.files import load_controller

    return load_controller(PAPER_CTRL_FILE)


# Property tests draw their examples from a fixed seed unless HYPOTHESIS_PROFILE=explore: CI must
# reproduce (the same examples on every machine and run); exploring with fresh random examples is a
# deliberate, local act. No example database is written into the clone.
def _hypothesis_profiles() -> None:
    import os

    from hypothesis import settings

    settings.register_profile("ci", derandomize=True, database=None, deadline=None, print_blob=True)
    settings.register_profile("explore", derandomize=False, deadline=None, print_blob=True)
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


_hypothesis_profiles()
