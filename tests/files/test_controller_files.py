"""Controller-file loading: validation, one-line errors, cascade conditions."""

from __future__ import annotations

import textwrap

import pytest

from higs_cli.errors import InputError
from higs_cli.io.files import check_controller_fits, load_controller, load_plant


def write(tmp_path, text):
    p = tmp_path / "ctrl.yaml"
    p.write_text(textwrap.dedent(text))
    return p


def test_paper_controller(paper_controller):
    assert paper_controller.type == "multi_higs"
    assert paper_controller.k_h == (0.5617, 0.6003)
    assert paper_controller.omega_h == (11516.0, 11560.0)
    assert paper_controller.implementation.sample_rate_hz == 80000


def test_scalar_values_are_accepted_for_a_single_higs(tmp_path):
    c = load_controller(write(tmp_path, "controller: {type: higs, k_h: 0.5, omega_h: 100}\n"))
    assert c.k_h == (0.5,) and c.omega_h == (100.0,) and c.n_channels == 1


@pytest.mark.parametrize(
    "text, field, message",
    [
        ("k_h: 1\n", "k_h", "unknown key"),
        ("name: x\n", "controller", "missing"),
        ("name: x\nstate_space: {A: [[-1]], B: [[1]], C: [[1]]}\n", "controller", "looks like a plant file"),
        ("controller: [1]\n", "controller", "mapping"),
        ("controller: {type: multi_higs, k_h: [1]}\n", "controller.omega_h", "missing"),
        ("controller: {type: multihigs, k_h: [1], omega_h: [1]}\n", "controller.type", "did you mean 'multi_higs'"),
        ("controller: {type: higs, k_h: 0, omega_h: 1}\n", "controller.k_h", "> 0"),
        ("controller: {type: higs, k_h: 1, omega_h: -1}\n", "controller.omega_h", ">= 0"),
        ("controller: {type: higs, k_h: [1, 2], omega_h: [1, 2]}\n", "controller.k_h", "expects 1 value"),
        ("controller: {type: cascade_higs, k_h: [1], omega_h: [1, 2]}\n", "controller.k_h", "expects 2 value"),
        ("controller: {type: multi_higs, k_h: [1, 2], omega_h: [1]}\n", "controller.omega_h", "one per channel"),
        ("controller: {type: multi_higs, k_h: [1, x], omega_h: [1, 1]}\n", "controller.k_h[1]", "number"),
        ("controller: {type: multi_higs, k_h: [1, .nan], omega_h: [1, 1]}\n", "controller.k_h[1]", "finite"),
        ("controller: {type: higs, k_h: 1, omega_h: 1, gain: 2}\n", "controller.gain", "unknown key"),
        ("controller: {type: higs, k_h: 1, omega_h: 1}\nimplementation: {delay_samples: -1}\n", "implementation.delay_samples", ">= 0"),
        ("controller: {type: higs, k_h: 1, omega_h: 1}\nimplementation: {output_limit: 0}\n", "implementation.output_limit", "> 0"),
        # k2*omega1 <= k1*omega2 violated: 2*10 > 1*5
        ("controller: {type: cascade_higs, k_h: [1, 2], omega_h: [10, 5]}\n", "controller.omega_h", "k2*omega1 <= k1*omega2"),
    ],
)
def test_malformed_controller_files(tmp_path, text, field, message):
    p = write(tmp_path, text)
    with pytest.raises(InputError) as info:
        load_controller(p)
    assert info.value.source == str(p)
    assert field in info.value.field
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_cascade_condition_boundary_is_allowed(tmp_path):
    c = load_controller(write(tmp_path, "controller: {type: cascade_higs, k_h: [1, 2], omega_h: [10, 20]}\n"))
    assert c.cascade_violations() == []


def test_controller_must_fit_the_plant(tmp_path, mems_plant):
    c = load_controller(write(tmp_path, "controller: {type: multi_higs, k_h: [1, 1, 1], omega_h: [1, 1, 1]}\n"))
    with pytest.raises(InputError, match="expected 2 gains"):
        check_controller_fits(mems_plant, c, "ctrl.yaml")
    c = load_controller(write(tmp_path, "controller: {type: higs, k_h: 1, omega_h: 1}\n"))
    with pytest.raises(InputError, match="SISO"):
        check_controller_fits(mems_plant, c, "ctrl.yaml")
    nonsquare = tmp_path / "ns.yaml"
    nonsquare.write_text("name: ns\nstate_space: {A: [[-1]], B: [[1, 1]], C: [[1]]}\n")
    with pytest.raises(InputError, match="square"):
        check_controller_fits(load_plant(nonsquare), c, "ctrl.yaml")


def test_implementation_override_can_reset_delay_to_zero():
    from higs_cli.plant import Implementation

    plant_imp = Implementation(sample_rate_hz=80000, delay_samples=1)
    assert plant_imp.merged(Implementation(delay_samples=0)).delay == 0
    assert plant_imp.merged(Implementation(sample_rate_hz=1000)).delay == 1
    assert plant_imp.merged(Implementation(sample_rate_hz=1000)).sample_rate_hz == 1000
    assert Implementation().delay == 0
