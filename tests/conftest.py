"""Shared fixtures: the bundled MEMS plant and the paper's controller."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MEMS_FILE = ROOT / "plants" / "mems_2dof.yaml"
PAPER_CTRL_FILE = ROOT / "configs" / "mems_2dof_paper.yaml"


@pytest.fixture(scope="session")
def mems_plant():
    from higs_cli.files import load_plant

    return load_plant(MEMS_FILE)


@pytest.fixture(scope="session")
def paper_controller():
    from higs_cli.files import load_controller

    return load_controller(PAPER_CTRL_FILE)
