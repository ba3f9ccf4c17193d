"""`higs design` end to end (real certify, sweep and simulate), exit codes, outputs."""

from __future__ import annotations

import json
import re

import pytest
from typer.testing import CliRunner

from higs_cli.cli.app import app
from tests.conftest import MEMS_FILE, PAPER_CTRL_FILE, PLANTS

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, ["design", *map(str, args)])


@pytest.fixture(scope="module")
def main_job(tmp_path_factory):
    d = tmp_path_factory.mktemp("design")
    res = invoke(MEMS_FILE, "-o", d / "ctrl.yaml", "--json", d / "design.json", "--report", d / "report",
                 "--compare", PAPER_CTRL_FILE, "-q")
    return d, res


def test_main_job_outputs(main_job, mems_plant):
    from higs_cli.io.files import load_controller
    from higs_cli.lti import dc_gain
    from higs_cli.synthesis.lmi import gain_report

    d, res = main_job
    assert res.exit_code == 0, res.output
    data = json.loads((d / "design.json").read_text())
    for key in ("controller", "lmi", "sweep", "certify_verdict", "dc_gain_increase"):
        assert key in data
    assert set(data["controller"]) >= {"type", "k_h", "omega_h"}
    assert set(data["lmi"]) >= {"objective", "status", "margin"}
    assert set(data["sweep"]) >= {"grid", "scores", "chosen", "rejected"}
    assert data["certify_verdict"] == mems_plant.expect["verdict"]
    ctrl = load_controller(d / "ctrl.yaml")          # loadable as is by `higs simulate`
    margin, inc = gain_report(dc_gain(mems_plant.ss), ctrl.k_h)
    assert margin > 0 and inc <= 3.0
    w = data["comparison"]["worst_settling_s"]
    assert w["designed"] <= w["reference"]           # no slower than the paper's design
    for f in ("sweep.png", "response.png", "report.md", "report.html", "design.json"):
        assert (d / "report" / f).stat().st_size > 0
    html = (d / "report" / "report.html").read_text()
    assert not re.search(r'src="(?!data:)', html)    # self-contained
    md = (d / "report" / "report.md").read_text()
    assert ("faster than" in md or "no slower than" in md) and "SLOWER" not in md


def test_simulate_accepts_the_written_file(main_job):
    d, _ = main_job
    res = runner.invoke(app, ["simulate", str(MEMS_FILE), "--controller", str(d / "ctrl.yaml")])
    assert res.exit_code == 0, res.output


def test_not_ni_refused_then_forced(tmp_path):
    # not NI and not Hurwitz (velocity output of a lossless mode): neither the NI theorem nor the
    # loop certificate applies, so design refuses (issue 11: a certifiable not-NI loop is designed)
    lossless = tmp_path / "v.yaml"
    lossless.write_text("name: v\nstate_space:\n  A: [[0, 1], [-1, 0]]\n  B: [[0], [1]]\n  C: [[0, 1]]\n")
    res = invoke(lossless, "-q")
    assert res.exit_code == 1 and "refused" in res.output
    plant = PLANTS / "noncollocated_chain2.yaml"
    # forced: K_h kept as designed (not certified by the loop certificate): no guarantee
    res = invoke(plant, "-q", "--force", "-o", tmp_path / "c.yaml")
    assert res.exit_code == 0, res.output
    assert "no stability guarantee" in res.output.lower()
    assert "no stability guarantee" in (tmp_path / "c.yaml").read_text()


@pytest.mark.parametrize("args", [("--margin", "-1"), ("--objective", "best"), ("--gain-fraction", "1.5"),
                                  ("--max-dc-gain-increase", "1"), ("--grid", "5:1:3"), ("--metric", "speed")])
def test_bad_options_exit_2(args):
    res = invoke(MEMS_FILE, *args)
    assert res.exit_code == 2 and res.output.count("\n") <= 2, res.output


def test_infeasible_margin_exit_1():
    res = invoke(MEMS_FILE, "--min-gain", "0.9", "--margin", "0.5", "-q")
    assert res.exit_code == 1 and "infeasible" in res.output


def test_readme_main_job_compares_with_the_paper(tmp_path):
    # `higs design plants/mems_2dof.yaml --report DIR` finds configs/mems_2dof_paper.yaml by itself
    res = invoke(MEMS_FILE, "--report", tmp_path / "r", "-q")
    assert res.exit_code == 0, res.output
    data = json.loads((tmp_path / "r" / "design.json").read_text())
    cmp = data["comparison"]
    assert cmp["reference"]["k_h"] == [0.5617, 0.6003]
    assert cmp["worst_settling_s"]["designed"] <= cmp["worst_settling_s"]["reference"]
