"""Done-when: the paper's MEMS loop under the 10 Hz pulse disturbance (docs/theory.md §8)."""

from __future__ import annotations

import numpy as np
import pytest

from higs_cli.errors import InputError
from higs_cli.plant import Implementation
from higs_cli.sim import Scenario, simulate


@pytest.fixture(scope="module")
def result(mems_plant, paper_controller):
    return simulate(mems_plant, paper_controller, Scenario(kind="pulse", duration_s=0.2))


def test_closed_loop_settles_at_least_twice_as_fast_on_both_axes(result):
    for ol, cl in zip(result.metrics["open_loop"], result.metrics["closed_loop"]):
        assert ol.settled and cl.settled and ol.edges == cl.edges == 4
        assert cl.settling_time_s * 2 <= ol.settling_time_s, (ol.output, ol.settling_time_s, cl.settling_time_s)
        assert cl.overshoot_pct < ol.overshoot_pct


def test_open_loop_settling_matches_the_modal_damping(result):
    """Open loop: lightly damped modes at -268 and -290 1/s; 2 % of the step is reached near
    about ln(50)/sigma (the envelope of a ~100 % ringing step). Check it within a modest margin."""
    for m in result.metrics["open_loop"]:
        assert 0.8 * np.log(50) / 290 < m.settling_time_s < 1.5 * np.log(50) / 268


def test_sector_and_dissipation_hold(result):
    inv = result.invariants
    assert inv["sector_max_violation"] == 0.0                 # exact by construction
    assert inv["dissipation_relative_violation"] < 1e-12      # only round-off (proof in invariants.py)
    assert inv["dissipation_backward_form_max_violation"] > 0  # the other form really fails: the check can see violations
    assert inv["projections"] > 0


def test_dc_gain_increase_and_settled_levels(result, mems_plant, paper_controller):
    """Positive feedback raises the DC gain by 1/(1 - lambda(G0 K)) (about 2.15 and 2.38 for the paper's K_h)."""
    dcc = result.dc_gain_change
    G0 = dcc["open_loop"]
    K = np.diag(paper_controller.k_h)
    lam = np.linalg.eigvals(G0 @ K).real
    np.testing.assert_allclose(dcc["factors"], np.sort(1 / (1 - lam)), rtol=1e-12)
    assert 2.1 < dcc["factors"][0] < 2.2 and 2.3 < dcc["factors"][1] < 2.45
    # the simulated closed loop at the end of the first "on" half period sits at Gcl w
    cl = result.closed_loop
    k_end = int(round(0.05 * 80000)) - 1
    np.testing.assert_allclose(cl.y[k_end], dcc["closed_loop"] @ np.full(2, 0.1), rtol=1e-6)


def test_result_dict_has_the_agreed_fields(result):
    d = result.to_dict()
    for key in ("metrics", "invariants", "engine", "sample_rate_hz", "steps"):
        assert key in d
    assert d["engine"] == "discrete" and d["sample_rate_hz"] == 80000 and d["steps"] == 16001
    for loop in ("open_loop", "closed_loop"):
        assert [m["output"] for m in d["metrics"][loop]] == ["x", "y"]
        assert set(d["metrics"][loop][0]) >= {"output", "peak", "overshoot_pct", "settling_time_s",
                                               "rise_time_s", "iae", "final_value"}


def test_one_sample_delay_changes_damping(mems_plant, paper_controller):
    """docs/theory.md §6: a computation delay changes the damping a lot; it must show in the settling time."""
    r0 = simulate(mems_plant, paper_controller, Scenario(duration_s=0.1))
    r1 = simulate(mems_plant, paper_controller, Scenario(duration_s=0.1),
                  implementation=Implementation(delay_samples=1))
    assert r1.implementation.delay_samples == 1
    s0 = [m.settling_time_s for m in r0.metrics["closed_loop"]]
    s1 = [m.settling_time_s for m in r1.metrics["closed_loop"]]
    assert all(abs(b - a) > 0.2 * a for a, b in zip(s0, s1))


def test_discrete_engine_needs_a_sample_rate(mems_plant, paper_controller):
    from dataclasses import replace

    plant = replace(mems_plant, implementation=Implementation())
    ctrl = replace(paper_controller, implementation=None)
    with pytest.raises(InputError, match="implementation.sample_rate_hz"):
        simulate(plant, ctrl, Scenario())
