"""`higs fit` on the command line (model file, JSON, report), the FRD-only tuning and `design --fit`.

(Unit-level shell tests of the fit engineer; the round-trip oracle tests are in test_roundtrip.py
and test_cli_roundtrip.py.)
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from unit_helpers import noisy_frd  # noqa: E402

from higs_cli.io.files import load_plant  # noqa: E402

MODEL_BASED_OMEGA_H = 19769.0  # `higs design beam_pinned_5modes` (time-domain sweep of the model), README


def _higs(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "higs_cli", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


@pytest.fixture(scope="module")
def chain_frd_dir(tmp_path_factory):
    """A plant file with 1 %-noise FRD data (frequencies in Hz, NPZ) of a 2x2 collocated chain."""
    d = tmp_path_factory.mktemp("fitshell")
    ss = load_plant("chain3_mimo_2x2").ss
    w = np.geomspace(4, 320, 450)
    frd = noisy_frd(ss, w, 0.01, seed=1)
    np.savez(d / "data.npz", frequency=w / (2 * np.pi), response=frd.response)
    (d / "plant.yaml").write_text("name: chain_frd\nfrd:\n  file: data.npz\n  frequency_unit: Hz\n")
    return d


def test_fit_writes_a_model_file_that_keeps_the_data(chain_frd_dir):
    d = chain_frd_dir
    (d / "out").mkdir(exist_ok=True)
    r = _higs("fit", "plant.yaml", "-o", "out/model.yaml", "--json", "out/fit.json", "--report", "out/rep",
              "-q", cwd=d)
    assert r.returncode == 0, r.stderr
    data = json.loads((d / "out/fit.json").read_text())
    assert data["model_file"] == "out/model.yaml" and data["method"] == "modal"
    assert data["certify"]["verdict"] in ("ni", "strictly_ni")
    # the chain's modes (eigenvalues of the true A): 20.38, 48.64, 63.78 rad/s
    assert [round(p["freq_rad_s"]) for p in data["poles"]] == [20, 49, 64]
    assert set(data["misfit"]) >= {"median_rel", "max_rel", "per_channel"}
    model = load_plant(d / "out/model.yaml")
    assert model.frd is not None and model.ss is not None
    assert np.allclose(model.frd.omega_rad_s, np.geomspace(4, 320, 450), rtol=1e-12)
    text = (d / "out/model.yaml").read_text()
    assert "file: ../data.npz" in text and "frequency_unit: Hz" in text
    # full precision: the model in the file reproduces the fit's misfit
    from higs_cli.lti import freqresp

    G = freqresp(model.ss, model.frd.omega_rad_s)
    err = np.linalg.norm(G - model.frd.response, axis=(1, 2)) / np.linalg.norm(model.frd.response, axis=(1, 2))
    assert np.isclose(np.median(err), data["misfit"]["median_rel"], rtol=1e-9)
    assert {"report.md", "report.html", "bode.png", "misfit.png"} <= {p.name for p in (d / "out/rep").iterdir()}
    _higs("certify", "out/model.yaml", "--json", "out/cert.json", cwd=d)
    agree = json.loads((d / "out/cert.json").read_text())["frd"]["model_agreement"]
    assert agree["median_rel_error"] < 0.03


@pytest.mark.parametrize("args, needle", [
    (("--band", "1:1000"), "--band"),
    (("--modes", "3", "--order", "6"), "--order"),
    (("--method", "loewner"), "--method"),
])
def test_fit_bad_input_is_one_line_exit_2(chain_frd_dir, args, needle):
    r = _higs("fit", "plant.yaml", "-q", *args, cwd=chain_frd_dir)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and needle in r.stderr and "Traceback" not in r.stderr


def test_fit_refuses_a_plant_without_data(tmp_path):
    r = _higs("fit", "chain2_collocated", "-q", cwd=tmp_path)
    assert r.returncode == 2 and "frd" in r.stderr and r.stderr.count("\n") == 1


def test_frd_only_tuning_uses_the_k_h_scaling_and_reports_the_reduction():
    from higs_cli.freq.loop import tune_omega_frd

    plant = load_plant("frd_beam_measured")
    k = 1.0 / plant.frd.response[0, 0, 0].real / 2  # half the DC limit, like a design's gain
    t = tune_omega_frd(plant, (k,), "higs")
    assert not t.warnings
    assert t.peak_reduction_db >= 12.0
    # omega_h acts through omega_h / (k_h w): halving k_h halves the choice (up to the grid)
    t2 = tune_omega_frd(plant, (k / 2,), "higs")
    assert abs(np.log(t2.omega_h[0] / t.omega_h[0] * 2)) < np.log(1.5)


def test_frd_only_tuning_warns_on_a_grid_edge():
    from higs_cli.freq.loop import tune_omega_frd

    plant = load_plant("frd_beam_measured")
    t = tune_omega_frd(plant, (1800.0,), "higs", grid=[10.0, 20.0, 40.0])
    assert any("edge" in w for w in t.warnings)


def test_frd_only_design_is_near_the_model_based_one_and_claims_no_stability(tmp_path):
    r = _higs("design", "frd_beam_measured", "-o", "c.yaml", "--json", "d.json", "-q", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    d = json.loads((tmp_path / "d.json").read_text())
    wh = d["controller"]["omega_h"][0]
    assert MODEL_BASED_OMEGA_H / 2 <= wh <= 2 * MODEL_BASED_OMEGA_H
    assert d["frd_tuning"]["peak_reduction_db"] >= 12.0
    text = d["guarantee_text"].lower()
    assert "no stability guarantee" in text and "stability guaranteed" not in text
    assert "stability guaranteed" not in (tmp_path / "c.yaml").read_text().lower()


def test_design_on_the_fit_says_the_guarantee_is_for_the_model(tmp_path):
    # omega_h fixed so that no sweep runs; the fit, the LMI and both loops are what is tested
    r = _higs("design", "frd_beam_measured", "--fit", "--omega-h", "19769", "--json", "d.json", "-q", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    d = json.loads((tmp_path / "d.json").read_text())
    assert d["guarantee"].startswith("fitted_model") and "fitted NI model" in d["guarantee_text"]
    assert "measured device" in d["guarantee_text"]
    assert d["fit"]["certify"]["verdict"] in ("ni", "strictly_ni")
    rows = {row["source"]: row for row in d["quasi_linear_loop"]["peaks"]}
    assert set(rows) == {"model", "frd"}
    assert rows["frd"]["reduction_db"] >= 12.0
    # the data are the model's own samples (noise-free): both loops have the same closed-loop peak
    assert abs(rows["frd"]["closed_loop_peak_db"] - rows["model"]["closed_loop_peak_db"]) < 1.0
