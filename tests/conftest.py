"""Shared fixtures: the bundled MEMS plant and the paper's controller."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]  # the repository (tests, benchmarks); the package is installed


def _import_installed_package():
    """Import ``higs_cli`` from the installed wheel, never from the source folder at the root.

    ``python -m pytest`` puts the working directory (the repository root, which holds the source folder
    ``higs_cli/``) first on ``sys.path``; the tests must exercise what ``pip install .`` installed, so
    a packaging mistake (a missing module or data file) fails them. PYTHONSAFEPATH does the same for
    every ``python -m higs_cli`` the tests start.
    """
    os.environ["PYTHONSAFEPATH"] = "1"
    saved = list(sys.path)
    sys.path[:] = [p for p in sys.path if Path(p or os.getcwd()).resolve() != ROOT]
    try:
        import higs_cli
    except ImportError as exc:
        raise pytest.UsageError("higs_cli is not installed: run `pip install \".[test]\"` first") from exc
    finally:
        sys.path[:] = saved
    if ROOT / "higs_cli" in Path(higs_cli.__file__).resolve().parents:
        raise pytest.UsageError(f"higs_cli was imported from the source tree ({higs_cli.__file__}), not the installed wheel")


_import_installed_package()

from higs_cli.data import configs_dir, plants_dir  # noqa: E402

PLANTS = plants_dir()    # bundled data, read from the installed package
CONFIGS = configs_dir()
MEMS_FILE = PLANTS / "mems_2dof.yaml"
# the published benchmark models beside the project (../shared/real_models; read there, never copied
# into it), or where HIGS_REAL_MODELS says; the tests that read them skip where the folder is absent
REAL_MODELS = Path(os.environ.get("HIGS_REAL_MODELS") or ROOT.parent / "shared" / "real_models")
PAPER_CTRL_FILE = CONFIGS / "mems_2dof_paper.yaml"


@pytest.fixture(scope="session")
def mems_plant():
    from higs_cli.io.files import load_plant

    return load_plant(MEMS_FILE)


@pytest.fixture(scope="session")
def paper_controller():
    from higs_cli.io.files import load_controller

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
