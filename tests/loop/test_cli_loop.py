"""`higs certify --controller`: verdicts, exit codes, the JSON `loop` object, one-line bad input."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from higs_cli.cli.app import app

LOOP_KEYS = {"verdict", "engine", "multipliers", "spr_margin", "spr_margin_at_rad_s", "certified_gain_scale",
             "checks", "P_min_eig", "decrease_max_eig", "plant_coordinates", "fixed_omega_h"}


def _run(*args):
    return CliRunner().invoke(app, list(args))


def test_mems_continuous_certified_json(tmp_path):
    out = tmp_path / "c.json"
    r = _run("certify", "mems_2dof", "--controller", "mems_2dof_paper", "--engine", "continuous", "--json", str(out))
    assert r.exit_code == 0, r.output
    loop = json.loads(out.read_text())["loop"]
    assert set(loop) == LOOP_KEYS
    assert loop["verdict"] == "certified" and loop["engine"] == "continuous"
    assert set(loop["multipliers"]) == {"tau", "nu"} and len(loop["multipliers"]["tau"]) == 2
    assert loop["spr_margin"] > 0 and loop["decrease_max_eig"] < 0 < loop["P_min_eig"]
    pc = loop["plant_coordinates"]  # the re-check in the plant file's coordinates decided it
    assert pc["passed"] and pc["decrease_max_eig"] < 0 < pc["positivity_min_eig"]
    assert all(c["passed"] for c in loop["checks"])


def test_mems_default_engine_is_discrete_and_common_gain_12_fails(tmp_path):
    ctrl = tmp_path / "k12.yaml"
    ctrl.write_text("controller:\n  type: multi_higs\n  k_h: [1.2, 1.2]\n  omega_h: [11516, 11560]\n")
    out = tmp_path / "d.json"
    r = _run("certify", "mems_2dof", "--controller", str(ctrl), "--json", str(out))
    assert r.exit_code == 1, r.output
    loop = json.loads(out.read_text())["loop"]
    assert loop["engine"] == "discrete" and loop["verdict"] == "not_certified"


@pytest.mark.parametrize("text, field", [
    ("controller:\n  type: higs\n  k_h: [0.5]\n  omega_h: [100]\n", "controller.k_h"),
])
def test_channel_mismatch_one_line(tmp_path, text, field):
    ctrl = tmp_path / "c.yaml"
    ctrl.write_text(text)
    r = _run("certify", "mems_2dof", "--controller", str(ctrl))
    assert r.exit_code == 2
    assert field in r.output and len(r.output.strip().splitlines()) == 1


def test_feedthrough_and_origin_pole_one_line(tmp_path):
    ctrl = tmp_path / "c.yaml"
    ctrl.write_text("controller:\n  type: higs\n  k_h: [0.5]\n  omega_h: [1]\n")
    for D, A, word in (("0.1", "[[0, 1], [-1, -0.1]]", "state_space.D"), ("0", "[[0, 1], [0, -1]]", "origin")):
        plant = tmp_path / "p.yaml"
        plant.write_text(f"name: p\nstate_space:\n  A: {A}\n  B: [[0], [1]]\n  C: [[1, 0]]\n  D: [[{D}]]\n")
        r = _run("certify", str(plant), "--controller", str(ctrl), "--engine", "continuous")
        assert r.exit_code == 2, r.output
        assert word in r.output and len(r.output.strip().splitlines()) == 1


def test_frd_only_plant_certified_on_measured_band_exit_1(tmp_path):
    import numpy as np

    w = np.logspace(-1, 1, 200)
    g = 1.0 / (1 - w ** 2 + 0.02j * w)
    csv = tmp_path / "g.csv"
    csv.write_text("frequency,G11_re,G11_im\n" + "\n".join(f"{x:.17g},{z.real:.17g},{z.imag:.17g}" for x, z in zip(w, g)) + "\n")
    plant = tmp_path / "f.yaml"
    plant.write_text("name: f\nfrd:\n  file: g.csv\n  frequency_unit: rad/s\n")
    ctrl = tmp_path / "c.yaml"
    ctrl.write_text("controller:\n  type: higs\n  k_h: [0.5]\n  omega_h: [1]\n")
    out = tmp_path / "f.json"
    r = _run("certify", str(plant), "--controller", str(ctrl), "--json", str(out))
    assert r.exit_code == 1, r.output
    assert json.loads(out.read_text())["loop"]["verdict"] == "certified_on_measured_band"


def test_engine_without_controller_is_usage_error():
    r = _run("certify", "mems_2dof", "--engine", "continuous")
    assert r.exit_code == 2
