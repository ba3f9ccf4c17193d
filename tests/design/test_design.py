"""design(): gatekeeping, the MEMS design against the paper's, the controller file round trip."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from higs_cli.errors import InputError, NegativeResult
from higs_cli.lti import dc_gain
from higs_cli.lti.models import modal_plant
from higs_cli.plant import Implementation, Plant
from higs_cli.sim.scenarios import Scenario
from higs_cli.synthesis import DesignOptions, controller_yaml
from higs_cli.synthesis import design_controller as design
from higs_cli.synthesis.lmi import gain_report
from tests.conftest import PLANTS


def stub_certify(plant, verdict):
    """Stand-in for higs_cli.ni.certify (only the fields design reads)."""
    return SimpleNamespace(verdict=verdict, dc_gain=dc_gain(plant.ss), nearby=None, summary=f"stub {verdict}")


def worst_settling(plant, ctrl, scenario):
    """Second path: the single-run engine and its own metrics (not the batch kernel)."""
    from higs_cli.sim.discrete import simulate_discrete
    from higs_cli.sim.metrics import output_metrics

    imp = plant.implementation.merged(ctrl.implementation)
    tr = simulate_discrete(plant.ss, ctrl, scenario, imp)
    ms = output_metrics(tr.t, tr.y, tr.w, scenario)
    assert all(m.settled for m in ms)
    return max(m.settling_time_s for m in ms)


@pytest.fixture(scope="module")
def mems_design(mems_plant):
    return design(mems_plant, DesignOptions(), certify_result=stub_certify(mems_plant, "ni_within_precision"))


def test_mems_design_meets_done_criteria(mems_plant, paper_controller, mems_design):
    r = mems_design
    margin, inc = gain_report(dc_gain(mems_plant.ss), r.controller.k_h)   # recomputed here
    assert margin > 0 and margin == pytest.approx(r.lmi.margin, rel=1e-9)
    assert inc <= 3.0 and inc == pytest.approx(r.dc_gain_increase, rel=1e-9)
    sc = Scenario()   # the paper's experiment: 10 Hz pulse train, amplitude 0.1, 0.2 s, 80 kHz
    ours = worst_settling(mems_plant, r.controller, sc)
    paper = worst_settling(mems_plant, paper_controller, sc)
    assert ours <= paper
    # the sweep kernel and the single-run engine agree on the chosen point
    assert np.max(r.sweep.chosen_dict()["settling_time_s"]) == pytest.approx(ours, abs=1.5 / 80000)
    # NI only within precision: the NI theorem covers a nearby plant, the loop certificate the printed model,
    # so that one comes first; certify_loop on the printed model (a second run) confirms it
    assert r.guarantee == "nearby_plant" and any("nearby NI plant" in n for n in r.notes)
    assert [(g["kind"], g["model"]) for g in r.guarantees] == [("loop_certificate", "as_given"),
                                                               ("ni_theorem", "nearby_ni_plant")]
    assert r.headline == r.guarantees[0]["text"] and "for the plant model as given" in r.headline
    from higs_cli.loop import certify_loop

    assert certify_loop(mems_plant, r.controller, engine="discrete", gain_range=False).certified
    assert r.controller.implementation.sample_rate_hz == 80000


def test_controller_file_round_trip(tmp_path, mems_plant, mems_design):
    from higs_cli.io.files import check_controller_fits, load_controller

    path = tmp_path / "ctrl.yaml"
    path.write_text(controller_yaml(mems_design))
    c = load_controller(path)
    check_controller_fits(mems_plant, c)
    np.testing.assert_allclose(c.k_h, mems_design.controller.k_h, rtol=1e-9)
    np.testing.assert_allclose(c.omega_h, mems_design.controller.omega_h, rtol=1e-9)
    margin, inc = gain_report(dc_gain(mems_plant.ss), c.k_h)   # the rounded file keeps the guarantee
    assert margin > 0 and inc <= 3.0
    assert c.implementation.sample_rate_hz == 80000
    assert c.extra["certify_verdict"] == "ni_within_precision"


def not_ni_plant():
    # a second mode with a negative residue: G(0) > 0 but not NI (physics: non-collocated)
    ss = modal_plant([2 * np.pi * 300, 2 * np.pi * 2000], [0.02, 0.02], np.array([[1.0, 1.0]]),
                     np.array([[1.0, -0.3]]))
    ss = type(ss)(ss.A, ss.B * 3e6, ss.C, ss.D)
    return Plant(name="nonni", ss=ss, implementation=Implementation(sample_rate_hz=40000), source_file="nonni.yaml")


def test_not_ni_is_refused_and_force_labels(tmp_path):
    plant = not_ni_plant()
    assert dc_gain(plant.ss)[0, 0] > 0
    opts = DesignOptions(scenario=Scenario(kind="step", duration_s=0.05), grid_points=7, refine_rounds=1)
    # issue 11: a not-NI plant is no longer refused when the loop certificate holds (K_h as designed or
    # its largest certified scale); the controller is then certified again from scratch
    from higs_cli.loop import certify_loop

    r0 = design(plant, opts, certify_result=stub_certify(plant, "not_ni"))
    assert r0.guarantee.startswith("loop_")
    assert certify_loop(plant, r0.controller, engine=r0.guarantee[5:], gain_range=False).verdict == "certified"
    from dataclasses import replace

    # forced: K_h kept as designed; here the loop certificate does not hold for it, so: no guarantee
    r = design(plant, replace(opts, force=True), certify_result=stub_certify(plant, "not_ni"))
    assert certify_loop(plant, r.controller, gain_range=False).verdict == "not_certified"
    assert r.guarantee == "none"
    assert any("NO STABILITY GUARANTEE" in w for w in r.warnings)
    text = controller_yaml(r)
    assert "no stability guarantee" in text


def test_cascade_design_respects_conditions(tmp_path):
    from higs_cli.io.files import load_controller

    ss = modal_plant([2 * np.pi * 500], [0.05], np.array([[1.0]]))
    ss = type(ss)(ss.A, ss.B * 1e7, ss.C, ss.D)
    plant = Plant(name="siso", ss=ss, implementation=Implementation(sample_rate_hz=20000), source_file="siso.yaml")
    opts = DesignOptions(ctrl_type="cascade_higs", scenario=Scenario(kind="step", duration_s=0.05),
                         grid_points=7, refine_rounds=2)
    r = design(plant, opts, certify_result=stub_certify(plant, "strictly_ni"))
    (k1, k2), (w1, w2) = r.controller.k_h, r.controller.omega_h
    g0 = dc_gain(ss)[0, 0]
    assert k1 * k2 * g0 < 1 and 1 / (1 - k1 * k2 * g0) <= 3.0 * (1 + 1e-12)
    assert k2 * w1 <= k1 * w2 * (1 + 1e-12)
    assert np.all(r.sweep.k_h[:, 1] * r.sweep.omega_h[:, 0] <= r.sweep.k_h[:, 0] * r.sweep.omega_h[:, 1] * (1 + 1e-12))
    p = tmp_path / "c.yaml"
    p.write_text(controller_yaml(r))
    assert load_controller(p).type == "cascade_higs"   # the loader re-checks the NNI condition
    assert r.guarantee == "theorem"


def test_non_square_plant_is_bad_input():
    ss = modal_plant([100.0], [0.1], np.array([[1.0], [0.5]]), np.array([[1.0]]))
    plant = Plant(name="ns", ss=ss, source_file="ns.yaml")
    with pytest.raises(InputError, match="square"):
        design(plant, DesignOptions(), certify_result=SimpleNamespace(verdict="ni", dc_gain=None, nearby=None))


def test_fixed_objective_sweeps_only_omega(mems_plant):
    opts = DesignOptions(objective="logdet", gain_fraction=0.9, grid_points=7, refine_rounds=1)
    r = design(mems_plant, opts, certify_result=stub_certify(mems_plant, "ni"))
    assert r.sweep.gain_fractions == (1.0,)
    assert np.allclose(r.sweep.k_h, np.array(r.controller.k_h)[None, :])
    assert r.lmi.gain_fraction == 0.9 and r.guarantee == "theorem"


def test_scenario_adapts_to_slow_plants(mems_plant):
    from higs_cli.synthesis.core import resolve_scenario

    sc, notes = resolve_scenario(mems_plant, DesignOptions())
    assert sc == Scenario() and not notes          # the paper's experiment, unchanged for the MEMS
    wd = 2 * np.pi * 50 * np.sqrt(1 - 0.02 ** 2)   # damped frequency of a 50 Hz mode
    plant = Plant(name="slow", ss=modal_plant([2 * np.pi * 50], [0.02], np.array([[1.0]])))
    sc, notes = resolve_scenario(plant, DesignOptions())
    assert sc.frequency_hz == pytest.approx(float(f"{wd / (2 * np.pi) / 100:.2g}"))
    assert sc.duration_s * sc.frequency_hz == pytest.approx(2.0)   # still two pulse periods
    fixed, _ = resolve_scenario(plant, DesignOptions(adapt_scenario=False))
    assert fixed == Scenario()


def test_pole_at_origin_is_refused_with_reason():
    # free mass + flexible mode: det A = 0, G(0) infinite (the theorem needs det A != 0)
    ss = modal_plant([0.0, 2 * np.pi * 40], [0.0, 0.02], np.array([[1.0, 1.0]]))
    plant = Plant(name="free", ss=ss, implementation=Implementation(sample_rate_hz=10000), source_file="free.yaml")
    with pytest.raises(NegativeResult, match="pole at s = 0"):
        design(plant, DesignOptions(), certify_result=SimpleNamespace(verdict="ni", dc_gain=None, nearby=None))


def test_frd_only_plant_uses_describing_function_and_says_so(tmp_path):
    from higs_cli.freq.loop import tune_omega_frd
    from higs_cli.io.files import load_controller, load_plant
    from higs_cli.report.design_report import write_report

    plant = load_plant(PLANTS / "frd_beam_measured.yaml")
    G0 = plant.frd.response[0].real   # stand-in for certify's FRD DC estimate
    cert = SimpleNamespace(verdict="ni", dc_gain=G0, nearby=None, summary="")
    r = design(plant, DesignOptions(), certify_result=cert)
    assert r.omega_method == "frd_describing_function" and r.sweep is None
    assert any("describing-function" in n for n in r.notes)
    assert r.lmi.k_h[0] == pytest.approx((2 / 3) / G0[0, 0], rel=1e-6)   # single HIGS closed form
    # issue 12: design takes the lowest omega_h within 1 dB of the DF peak optimum (objective peak_low_gain)
    direct = tune_omega_frd(plant, r.lmi.k_h, "higs", objective="peak_low_gain")
    assert r.controller.omega_h == pytest.approx(direct.omega_h)
    assert r.guarantee == "data_only" and "no stability guarantee" in r.guarantee_text
    write_report(tmp_path, plant, r, DesignOptions(), None)
    assert "describing-function" in (tmp_path / "report.md").read_text()
    (tmp_path / "c.yaml").write_text(controller_yaml(r))
    assert load_controller(tmp_path / "c.yaml").extra["omega_method"] == "frd_describing_function"


def test_certified_synthesis_searches_inside_the_certified_set():
    """noncollocated_chain2 is not NI: K_h is bounded by the loop certificate's certified range before the
    sweep; every swept gain lies inside it, omega_h is tuned for the delivered gains, and a second
    certificate run on the delivered controller holds."""
    from higs_cli.io.files import load_plant
    from higs_cli.loop import certify_loop

    plant = load_plant(PLANTS / "noncollocated_chain2.yaml")
    r = design(plant, DesignOptions())
    cap = r.loop_check.certified_gain_scale
    assert 0 < cap < 1 and r.guarantees[0]["kind"] == "loop_certificate" and r.guarantee == "loop_continuous"
    optimum = np.array(r.lmi.optimum_loop_gain)
    assert np.all(r.sweep.k_h <= cap * optimum * (1 + 1e-9))          # the search never left the set
    assert r.lmi.gain_fraction <= cap * (1 + 1e-9)
    i = r.sweep.chosen
    assert tuple(r.sweep.k_h[i]) == pytest.approx(r.controller.k_h, rel=1e-12)   # the pair scored is delivered
    assert tuple(r.sweep.omega_h[i]) == r.controller.omega_h
    again = certify_loop(plant, r.controller, engine="continuous", gain_range=False)
    assert again.certified
    # above the certified range the certificate fails: the bound is the certificate's, not a safety factor
    from dataclasses import replace

    over = replace(r.controller, k_h=tuple(1.05 * cap * optimum))
    assert not certify_loop(plant, over, engine="continuous", gain_range=False).certified
    d = r.delivered
    assert d.worst_settling_s < d.open_loop_worst_settling_s


def test_certified_synthesis_delivers_nothing_that_does_not_damp(tmp_path):
    """On the short pulse (the scenario fixed, so not slowed) no certified K_h settles: exit 1, no file."""
    from typer.testing import CliRunner

    from higs_cli.cli.app import app

    out = tmp_path / "c.yaml"
    res = CliRunner().invoke(app, ["design", str(PLANTS / "noncollocated_chain2.yaml"), "--pulse-hz", "0.036",
                                   "--duration", "55.6", "-o", str(out)])
    assert res.exit_code == 1, res.output
    assert "certified gain range" in res.output and not out.exists()
