"""Fixtures for the codegen tests; puts this folder on sys.path for the helper modules (cbuild, engine_nofma)."""

import sys
import textwrap
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from higs_cli.io.files import load_controller, load_plant


@pytest.fixture(scope="session")
def mems():
    return load_plant("mems_2dof"), load_controller("mems_2dof_paper")


CASCADE_YAML = textwrap.dedent("""\
    name: chain2_cascade
    controller:
      type: cascade_higs
      k_h: [100.0, 5.0]
      omega_h: [30.0, 30.0]
    implementation:
      sample_rate_hz: 1000
""")


@pytest.fixture(scope="session")
def cascade_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("ctrl") / "chain2_cascade.yaml"
    path.write_text(CASCADE_YAML)
    return path


@pytest.fixture(scope="session")
def chain2(cascade_file):
    return load_plant("chain2_collocated"), load_controller(cascade_file)
