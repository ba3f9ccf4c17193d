"""Robust design for a family (`higs design PLANT --family`, docs/families.md "Robust design").

The delivered controller's family certificate is decided again by an independent call; the reported
worst-case settling is compared with a fresh simulation of that member through the public
``higs_cli.simulate`` (rebuilt from its reported scales, and from the plant file the design wrote), and
the worst case with a second computation over every member (enumerated independently) and with the
batch kernel's worst case at the chosen omega_h.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

import higs_cli
from higs_cli.cli.app import app
from higs_cli.errors import ArgumentError, NegativeResult
from higs_cli.family import certify_family_loop, draw_members, make_family, member_plant
from higs_cli.io.family_files import load_family
from higs_cli.verdicts import FamilyVerdict
from tests.conftest import PLANTS

runner = CliRunner()
FREQ = [0.95, 1.05]


def settling(run) -> float | None:
    """Worst output's 2 % settling of a simulate run (None when an output did not settle)."""
    ms = run.metrics["closed_loop"]
    return None if not all(m.settled for m in ms) else max(m.settling_time_s for m in ms)


def digits4(x: float) -> str:
    return f"{x:.4g}"


@pytest.fixture(scope="module")
def family_file(tmp_path_factory):
    data = yaml.safe_load((PLANTS / "spillover_hf.yaml").read_text())
    data["family"] = {"modes": {"all": {"frequency": FREQ}}}
    path = tmp_path_factory.mktemp("family") / "spillover_hf_family.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def robust(family_file):
    return higs_cli.design(family_file, family=True)


@pytest.fixture(scope="module")
def fam(family_file):
    return make_family(load_family(family_file))


def test_delivered_controller_family_certificate_holds(robust, fam):
    fd = robust.family
    assert fd.certificate.family_verdict == FamilyVerdict.CERTIFIED
    # decided again from the file, for the delivered controller (the certificate holds for every omega_h)
    again = certify_family_loop(fam, robust.controller, interval_scale=False)
    assert again.family_verdict == FamilyVerdict.CERTIFIED
    assert again.margin_lower_bound > 0
    # K_h is c x the nominal design's (the LMI's scaling: equal up to its round-off)
    np.testing.assert_allclose(robust.controller.k_h, np.array(fd.nominal_k_h) * fd.gain_scale, rtol=1e-9)
    # the nominal K_h is refuted for the family here, so c < 1 came from the bisection; every larger c tried failed
    assert fd.bisection[0] == (1.0, FamilyVerdict.NOT_CERTIFIED) and 0 < fd.gain_scale < 1
    assert all(v != FamilyVerdict.CERTIFIED for c, v in fd.bisection if c > fd.gain_scale)
    assert len(fd.bisection) == 1 + fd.bisection_steps


def test_reported_worst_settling_matches_simulation_of_that_member(robust, fam):
    fd = robust.family
    st = fd.settings
    ctrl = robust.controller
    assert st["engine"] == "discrete" and st["sample_rate_hz"] == ctrl.implementation.sample_rate_hz
    assert st["delay_samples"] == ctrl.implementation.delay and st["scenario"] == robust.scenario.to_dict()
    w = fd.worst_member
    assert w.params is not None and fd.worst_settling_s is not None
    plant = member_plant(fam, np.array(w.params))
    run = higs_cli.simulate(plant, ctrl, robust.scenario, engine=st["engine"])
    assert digits4(settling(run)) == digits4(fd.worst_settling_s)
    # the worst member is no better than the nominal plant with the same controller
    assert fd.worst_settling_s >= robust.delivered.worst_settling_s


def test_worst_case_is_the_max_over_the_members(robust, fam, family_file):
    fd = robust.family
    # the members: the nominal plant, the 2^3 corners (enumerated here independently), 16 draws with seed 0
    corners = {tuple(p) for p in itertools.product(FREQ, repeat=3)}
    got = [m.params for m in fd.members]
    assert got[0] is None and len(got) == 1 + 8 + 16
    assert {tuple(row[0] for row in p) for p in got[1:9]} == corners
    assert all(row[1:] == [1.0, 1.0] for p in got[1:] for row in p)
    np.testing.assert_array_equal(np.array(got[9:]), draw_members(fam, 16, 0))
    # a second computation: every member simulated again, the max taken here
    plants = [higs_cli.api.as_plant(family_file)] + [member_plant(fam, np.array(p)) for p in got[1:]]
    times = [settling(higs_cli.simulate(p, robust.controller, robust.scenario)) for p in plants]
    assert all(t is not None for t in times)
    assert [m.worst_settling_s for m in fd.members] == times
    assert fd.worst == int(np.argmax(times)) and fd.worst_settling_s == max(times)
    sp = fd.spread
    assert (sp["min_s"], sp["median_s"], sp["max_s"]) == (min(times), float(np.median(times)), max(times))
    # the batch kernel's worst case at the chosen omega_h (what the sweep scored) is the same figure
    sw = robust.sweep
    assert np.allclose(sw.omega_h[sw.chosen], robust.controller.omega_h, rtol=0, atol=0)
    assert digits4(float(np.max(sw.settling_time_s[sw.chosen]))) == digits4(max(times))


def test_a_member_that_does_not_settle_makes_the_point_worst():
    from types import SimpleNamespace

    from higs_cli.synthesis.family_design import worst_case
    from higs_cli.synthesis.sweep import _aggregate, best_index, score_runs

    def res(st, settled):
        st = np.array(st, float)[:, None]
        return SimpleNamespace(settling_time_s=st, overshoot_pct=np.zeros_like(st), iae=st.copy(),
                               diverged=np.zeros(st.shape[0], bool), settled=np.array(settled)[:, None])

    # run 0 is the best for member 1 and settles far sooner there, but member 2 does not settle at run 0
    wc = worst_case([res([0.1, 0.5, 0.4], [True, True, True]), res([0.2, 0.3, 0.6], [False, True, True])])
    np.testing.assert_array_equal(wc.settling_time_s[:, 0], [0.2, 0.5, 0.6])
    assert wc.settled[:, 0].tolist() == [False, True, True]
    agg = _aggregate(wc)
    scores, reasons = score_runs(agg, "settling", (1.0, 1.0, 1.0), {}, None)
    assert reasons[0] == "unsettled" and np.isnan(scores[0])
    assert best_index(scores, agg["iae"]) == 1        # the smallest worst case among the points that settle


def test_bisection_finds_the_largest_dyadic_scale(monkeypatch):
    from higs_cli.synthesis import family_design as fdm

    limit = 0.7  # a certificate that holds for k_h <= 0.7: after 6 steps c = floor(0.7 * 64) / 64
    fake = type("F", (), {"name": "f"})()

    def certify(_fam, _ctype, k, _budget):
        ok = float(k[0]) <= limit
        return type("R", (), {"family_verdict": FamilyVerdict.CERTIFIED if ok else FamilyVerdict.NOT_CERTIFIED,
                              "reason": ""})()

    monkeypatch.setattr(fdm, "_certify_gains", certify)
    c, _res, tried = fdm.family_gain_scale(fake, "higs", lambda s: (s,))
    assert c == np.floor(limit * 2 ** fdm.BISECTION_STEPS) / 2 ** fdm.BISECTION_STEPS
    assert len(tried) == 1 + fdm.BISECTION_STEPS
    limit = 1e-3  # below 1/64: no scale tried is certified, nothing is delivered
    with pytest.raises(NegativeResult, match="no scale c"):
        fdm.family_gain_scale(fake, "higs", lambda s: (s,))


def test_family_argument_errors(family_file):
    with pytest.raises(ArgumentError, match="family=True reads the family: block of a plant file"):
        higs_cli.design(higs_cli.api.as_plant(family_file), family=True)
    with pytest.raises(ArgumentError, match="expected True or a Family"):
        higs_cli.design(family_file, family="yes")


def test_cli_robust_design(family_file, tmp_path):
    out = tmp_path / "ctrl.yaml"
    res = runner.invoke(app, ["design", str(family_file), "--family", "-o", str(out), "--json", str(tmp_path / "d.json"),
                              "--report", str(tmp_path / "rep"), "-q"])
    assert res.exit_code == 0, res.output
    assert "family certified" in res.output
    data = json.loads((tmp_path / "d.json").read_text())["family"]
    assert data["family_verdict"] == FamilyVerdict.CERTIFIED
    assert set(data) >= {"gain_scale", "bisection", "members_simulated", "worst_member", "worst_settling_s", "spread",
                         "settings", "margin_lower_bound"}
    assert data["members_simulated"] == {"nominal": 1, "corners": 8, "draws": 16, "seed": 0, "total": 25}
    assert data["spread"]["max_s"] == data["worst_settling_s"]
    for f in ("report.md", "report.html", "design.json", "sweep.png", "response.png", "family.png", "worst_member.yaml"):
        assert (tmp_path / "rep" / f).stat().st_size > 0
    assert "Family (robust design)" in (tmp_path / "rep" / "report.md").read_text()
    # the written worst member, simulated by the command line with the written controller file
    sim = runner.invoke(app, ["simulate", str(tmp_path / "rep" / "worst_member.yaml"), "--controller", str(out),
                              "--json", str(tmp_path / "s.json")])
    assert sim.exit_code == 0, sim.output
    closed = json.loads((tmp_path / "s.json").read_text())
    st = [m["settling_time_s"] for m in closed["metrics"]["closed_loop"]]
    assert digits4(max(st)) == digits4(data["worst_settling_s"])


def test_cli_family_without_family_block_is_bad_input(tmp_path):
    res = runner.invoke(app, ["design", str(PLANTS / "spillover_hf.yaml"), "--family", "-q"])
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "family" in lines[0] and "Traceback" not in res.output


def test_cli_family_with_fit_is_a_usage_error(family_file):
    res = runner.invoke(app, ["design", str(family_file), "--family", "--fit", "-q"])
    assert res.exit_code == 2 and "--family" in res.output
