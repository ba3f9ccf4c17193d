"""`design` with the loop certificate: not-NI plants get a certified controller without --force."""

from __future__ import annotations

import numpy as np

from higs_cli.io.files import load_plant
from higs_cli.loop import certify_loop
from higs_cli.synthesis import DesignOptions
from higs_cli.synthesis import design_controller as design
from tests.loop.oracle import certificate_definite


def test_spillover_designed_without_force_is_certified():
    plant = load_plant("spillover_hf")
    r = design(plant, DesignOptions())
    assert r.certify_verdict == "not_ni"
    assert r.guarantee.startswith("loop_")
    assert "loop certificate" in r.guarantee_text and ("sampled loop" in r.guarantee_text or "continuous" in r.guarantee_text)
    # the controller written is certified again from scratch (same engine as the design's implementation)
    again = certify_loop(plant, r.controller, engine=r.guarantee.split("_", 1)[1], gain_range=False)
    assert again.verdict == "certified"
    assert again.plant_check.passed and certificate_definite(again, plant.ss) == (True, True)


def test_mems_design_states_both_statements(mems_plant):
    r = design(mems_plant, DesignOptions())
    assert r.certify_verdict == "ni_within_precision"
    assert r.guarantee == "nearby_plant"  # the NI statement, for the nearby plant ...
    # ... and the loop certificate for the printed plant, in the notes and in the controller file
    loop = r.controller.extra["loop_guarantee"]
    assert "loop certificate" in loop and "model as given" in loop and "sampled loop" in loop
    from higs_cli.synthesis import controller_yaml

    assert "loop_guarantee" in controller_yaml(r)
    assert np.all(np.asarray(r.controller.k_h) > 0)
