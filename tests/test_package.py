"""The installed package carries its data: every bundled file the docs name, read through higs_cli.data.

CI installs the package non-editable (`pip install ".[test]"`) and the suite imports it from
site-packages (tests/conftest.py refuses the source folder higs_cli/ at the root, and sets
PYTHONSAFEPATH for the commands it starts), so a file missing from the wheel fails here rather than on
a user's machine.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import higs_cli
from higs_cli import data

ROOT = Path(__file__).resolve().parents[1]


def _documented_plants() -> set[str]:
    text = (data.plants_dir() / "README.md").read_text()
    return set(re.findall(r"^\| `(\w+)\.yaml`", text, re.M))


def test_every_documented_plant_ships_and_loads():
    from higs_cli.io.files import load_plant

    shipped = set(data.names("plant"))
    documented = _documented_plants()
    assert "mems_2dof" in documented and len(documented) >= 14
    assert documented == shipped, (documented ^ shipped)
    for name in sorted(shipped):
        plant = load_plant(name)                       # by bare name, as a user types it
        assert plant.name == name
        assert plant.ss is not None or plant.frd is not None
    beam = load_plant("frd_beam_measured")             # its CSV is package data too
    assert beam.frd is not None and beam.frd.omega_rad_s.size == 400


def test_paper_controller_ships():
    from higs_cli.io.files import load_controller

    assert "mems_2dof_paper" in data.names("controller")
    ctrl = load_controller("mems_2dof_paper")
    assert ctrl.type == "multi_higs" and len(ctrl.k_h) == 2


def test_bare_names_work_from_any_folder(tmp_path):
    """`higs certify mems_2dof` in an empty folder finds the bundled plant (exit 1: ni_within_precision)."""
    r = subprocess.run([sys.executable, "-m", "higs_cli", "certify", "mems_2dof", "--json", "-"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert r.returncode == 1, r.stderr
    assert '"ni_within_precision"' in r.stdout


def test_an_existing_file_wins_over_a_bundled_name(tmp_path):
    (tmp_path / "mems_2dof").write_text("name: [unclosed\n")
    r = subprocess.run([sys.executable, "-m", "higs_cli", "certify", "mems_2dof"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "mems_2dof" in r.stderr


def test_version_has_one_source():
    from importlib.metadata import version

    assert version("higs") == higs_cli.__version__


def test_the_suite_runs_the_installed_wheel_not_the_source_tree():
    assert ROOT / "higs_cli" not in Path(higs_cli.__file__).resolve().parents
    r = subprocess.run([sys.executable, "-c", "import higs_cli; print(higs_cli.__file__)"],
                       capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 0 and ROOT / "higs_cli" not in Path(r.stdout.strip()).resolve().parents, r.stdout


def test_the_specified_top_level_with_real_data_folders():
    for name in ("pyproject.toml", "higs_cli", "configs", "tests", "plants", "README.md"):
        assert (ROOT / name).exists(), name
    for folder in ("plants", "configs"):
        assert (ROOT / folder).is_dir() and not (ROOT / folder).is_symlink(), folder
    assert not (ROOT / "src").exists()
    # every bundled file in the repository is in the wheel, byte for byte
    for folder, installed in (("plants", data.plants_dir()), ("configs", data.configs_dir())):
        for f in (ROOT / folder).rglob("*"):
            if f.is_file():
                twin = installed / f.relative_to(ROOT / folder)
                assert twin.is_file() and twin.read_bytes() == f.read_bytes(), f


def test_every_subpackage_of_the_source_is_listed_in_pyproject():
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    source = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "higs_cli").rglob("__init__.py")}
    assert source <= listed, source - listed
    import importlib

    for name in sorted(source):
        importlib.import_module(name)                  # installed, not only listed
