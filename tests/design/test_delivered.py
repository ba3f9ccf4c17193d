"""`higs design` delivers what it reports: every figure is the written controller's.

The design's figures (design.json ``delivered``, the controller file's ``design:`` block, report.md)
are compared with a second, independent run: ``higs simulate`` (or ``higs freq`` for an FRD-only
plant) on the written controller file, in a fresh command, reading only the files.
"""

from __future__ import annotations

import json
import re

import pytest
import yaml
from typer.testing import CliRunner

from higs_cli.cli.app import app
from tests.conftest import PLANTS

runner = CliRunner()


def run(*args) -> str:
    res = runner.invoke(app, [str(a) for a in args])
    assert res.exit_code == 0, res.output
    return res.output


def same(a, b) -> bool:
    """Equal to 4 significant digits (half a unit of the 4th digit: a value on a rounding tie such as
    17605 samples / 20 kHz = 0.88025 s prints as 0.8802 or 0.8803 depending on its last bit)."""
    return abs(float(a) - float(b)) <= 5e-5 * max(abs(float(a)), abs(float(b)))


def designed(tmp_path, plant):
    ctrl, js, rep = tmp_path / "c.yaml", tmp_path / "d.json", tmp_path / "report"
    run("design", plant, "-o", ctrl, "--json", js, "--report", rep, "--no-compare", "-q")
    return ctrl, json.loads(js.read_text()), yaml.safe_load(ctrl.read_text()), (rep / "report.md").read_text()


def check_time_domain(tmp_path, plant):
    ctrl, data, ctrl_file, md = designed(tmp_path, plant)
    sim = tmp_path / "s.json"
    run("simulate", plant, "--controller", ctrl, "--json", sim)   # repeats the file's design.scenario
    s = json.loads(sim.read_text())
    d = data["delivered"]
    closed = s["metrics"]["closed_loop"]
    for mine, theirs, ratio in zip(d["outputs"], closed, s["dc_gain_change"]["diagonal_ratio"]):
        assert same(mine["peak"], theirs["peak"])
        assert same(mine["settling_time_s"], theirs["settling_time_s"])
        assert mine["settled"] == theirs["settled"]
        assert same(mine["dc_gain_ratio"], ratio)
    worst = max(m["settling_time_s"] for m in closed)
    assert all(m["settled"] for m in closed), "the delivered controller settles"
    assert same(d["worst_settling_s"], worst) and same(ctrl_file["design"]["worst_settling_s"], worst)
    # the report's table shows the same values (its own rounding: 4 significant digits)
    for mine in d["outputs"]:
        st = mine["settling_time_s"]
        text = f"{st * 1e3:.4g} ms" if st < 1 else f"{st:.4g} s"
        assert re.search(rf"\| designed \| {re.escape(mine['output'])} \|[^\n]*\| {re.escape(text)} \|", md), text
    return data, ctrl_file


@pytest.mark.parametrize("plant", ["chain2_collocated", "noncollocated_chain2", "spillover_hf"])
def test_simulate_repeats_the_design_figures(tmp_path, plant):
    data, ctrl_file = check_time_domain(tmp_path, PLANTS / f"{plant}.yaml")
    if plant != "chain2_collocated":   # not NI: certified synthesis, the loop certificate is the guarantee
        assert data["guarantees"][0]["kind"] == "loop_certificate"
        assert d_open_loop_slower(data)


def d_open_loop_slower(data) -> bool:
    d = data["delivered"]
    return d["open_loop_worst_settling_s"] is None or d["worst_settling_s"] < d["open_loop_worst_settling_s"]


def test_fitted_model_figures_are_repeated(tmp_path):
    model = tmp_path / "model.yaml"
    run("fit", PLANTS / "frd_beam_measured.yaml", "-o", model)
    check_time_domain(tmp_path, model)


def test_frd_only_figures_are_repeated_by_freq(tmp_path):
    plant = PLANTS / "frd_beam_measured.yaml"
    ctrl, data, _, md = designed(tmp_path, plant)
    fr = tmp_path / "f.json"
    runner.invoke(app, ["freq", str(plant), "--controller", str(ctrl), "--json", str(fr)])
    f = json.loads(fr.read_text())
    theirs = [(r["source"], p["channel"], p["reduction_db"], p["closed_loop_peak_db"])
              for r in f["responses"] for p in r["peaks"]]
    mine = [(r["source"], r["output"], r["reduction_db"], r["closed_loop_peak_db"]) for r in data["delivered"]["outputs"]]
    assert [m[:2] for m in mine] == [t[:2] for t in theirs] and len(mine) > 0
    assert all(same(m[2], t[2]) and same(m[3], t[3]) for m, t in zip(mine, theirs))
    assert data["guarantees"][0]["kind"] == "data_only"


def test_mems_report_opens_with_the_loop_certificate_for_the_printed_model(tmp_path, mems_plant):
    from higs_cli.io.files import load_controller
    from higs_cli.loop import certify_loop

    ctrl, data, ctrl_file, md = designed(tmp_path, PLANTS / "mems_2dof.yaml")
    first = md.split("\n## ")[0]
    assert "loop certificate" in first and "for the plant model as given" in first
    assert data["guarantees"][0] == {**data["guarantees"][0], "kind": "loop_certificate", "engine": "discrete",
                                     "model": "as_given"}
    assert [g["kind"] for g in ctrl_file["design"]["guarantees"]] == [g["kind"] for g in data["guarantees"]]
    # the certificate holds for the printed model and the written (rounded) controller: a second run
    assert certify_loop(mems_plant, load_controller(ctrl), engine="discrete", gain_range=False).certified


def test_codegen_refuses_a_stand_in_rate_unless_given(tmp_path):
    ctrl = tmp_path / "c.yaml"
    run("design", PLANTS / "spillover_hf.yaml", "-o", ctrl, "-q")   # the plant file sets no sample rate
    text = ctrl.read_text()
    assert yaml.safe_load(text)["design"]["sample_rate_source"] == "stand-in" and "STAND-IN" in text
    res = runner.invoke(app, ["codegen", str(ctrl), "--out", str(tmp_path / "c1")])
    assert res.exit_code == 2 and res.output.strip().count("\n") == 0, res.output
    assert "stand-in" in res.output and "--sample-rate-hz" in res.output and not (tmp_path / "c1").exists()
    run("codegen", ctrl, "--out", tmp_path / "c2", "--sample-rate-hz", "12500")
    header = (tmp_path / "c2" / "higs_ctrl.h").read_text()
    assert re.search(r"SAMPLE_RATE_HZ\s+12500(\.0)?\b", header), header
