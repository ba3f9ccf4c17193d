"""Measured data next to a model: a data violation decides only beyond the data's own scatter (issue 12).

Oracles: the noise is generated here (its true level is known), the true plants are certified on their
own by the exact model test, and the bundled frd_beam_measured data are beam_pinned_5modes sampled
without noise (its plant file says so).
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

from higs_cli.io.files import load_plant
from higs_cli.lti import freqresp
from higs_cli.lti.models import modal_plant
from higs_cli.ni import certify
from higs_cli.ni.frd import frd_lambda
from higs_cli.ni.frd_noise import KAPPA, scatter_level
from higs_cli.plant import FrequencyData, Plant

DATA_CHECK = "data agree with an NI model within their scatter"
PHI = np.array([[1.0, 0.4], [0.3, 1.0]])
W = np.logspace(1, 5, 600)


def _model():
    return modal_plant([100.0, 700.0], [0.02, 0.01], PHI)


def _noise(shape, level, seed):
    rng = np.random.default_rng(seed)
    return level * (rng.normal(size=shape) + 1j * rng.normal(size=shape)) / np.sqrt(2)  # E|n|^2 = level^2


def test_noisy_data_of_a_strictly_ni_model_keep_the_verdict():
    ss = _model()
    G = freqresp(ss, W)
    Gd = G * (1 + _noise(G.shape, 0.01, 12))
    lam, _ = frd_lambda(FrequencyData(W, Gd))
    assert np.sum(lam < 0) > 20  # the premise: 1 % noise puts many points below 0
    r = certify(Plant(name="noisy", ss=ss, frd=FrequencyData(W, Gd, "synthetic")))
    assert r.verdict == "strictly_ni"
    c = r.check(DATA_CHECK)
    assert c.passed and "radius" in c.detail and "rad/s" in c.detail
    sc = r.frd["scatter"]
    assert sc["within_scatter"] and not sc["decisive"] and sc["worst"]["ratio"] <= 1.0
    assert sc["worst"]["worst"] < 0 < sc["worst"]["radius"]
    assert not any(b.source == "frd" for b in r.violation_bands)
    assert "not decisive" in r.summary
    # the estimated level against the generated one: rms 1 % of each entry, ||e||_F / ||G||_2 in [1, sqrt 2] %
    assert 0.008 <= sc["relative_scatter_median"] <= 0.0142 * 1.2


@pytest.mark.parametrize("case", ["delay_2us", "non_collocated"])
def test_a_real_data_violation_well_above_the_noise_still_decides(case):
    ss = _model()
    if case == "delay_2us":
        G_true = freqresp(ss, W) * np.exp(-2e-6j * W)[:, None, None]
    else:  # the second mode's output shape flipped: the true plant is not NI near 700 rad/s
        true = modal_plant([100.0, 700.0], [0.02, 0.01], PHI, PHI * np.array([1.0, -1.0]))
        assert certify(Plant(name="true", ss=true)).verdict == "not_ni"
        G_true = freqresp(true, W)
    Gd = G_true * (1 + _noise(G_true.shape, 0.01, 5))
    lam_true, _ = frd_lambda(FrequencyData(W, G_true))
    # the premise: somewhere the noise-free violation is 3x what 1 % noise can move (2 kappa 1.42 %)
    scale = np.linalg.norm(G_true, ord=2, axis=(1, 2))
    assert np.min(lam_true / scale) < -3 * 2 * KAPPA * 0.0142
    k = int(np.argmin(lam_true / scale))
    r = certify(Plant(name=case, ss=ss, frd=FrequencyData(W, Gd, "synthetic")))
    assert r.verdict == "not_ni"
    assert r.check("strictly NI (A Hurwitz, j(G - G*) > 0 on (0, inf))").passed  # the model alone is
    assert not r.check(DATA_CHECK).passed and r.frd["scatter"]["decisive"]
    frd_bands = [b for b in r.violation_bands if b.source == "frd"]
    assert any(b.lo_rad_s <= W[k] <= b.hi_rad_s for b in frd_bands), (W[k], frd_bands)


def test_a_smooth_model_error_is_not_taken_for_scatter():
    """Noise-free data of a delayed plant: the residual (about w tau) is large, its scatter is round-off."""
    G = freqresp(_model(), W)
    lev = scatter_level(G * np.exp(-2e-6j * W)[:, None, None], G)
    rel = lev.sigma / np.linalg.norm(G, ord=2, axis=(1, 2))
    assert np.max(np.abs(np.exp(-2e-6j * W) - 1)) > 0.1
    assert np.median(rel) < 1e-4


@settings(max_examples=15, deadline=None, derandomize=True)
@given(level=hs.floats(1e-4, 0.05), seed=hs.integers(0, 2**31 - 1))
def test_scatter_level_recovers_the_generated_noise(level, seed):
    """SISO: ||e|| / ||G|| has rms `level` exactly, so the median estimate must be near it."""
    ss = modal_plant([100.0, 700.0], [0.02, 0.01], np.array([[1.0, 0.5]]))
    G = freqresp(ss, W)
    lev = scatter_level(G * (1 + _noise(G.shape, level, seed)), G)
    assert 0.8 * level <= lev.rel_median <= 1.25 * level


def test_bundled_beam_data_with_the_beam_model():
    """The bundled data are the model sampled without noise: no measured point violates, the scatter is
    round-off, and the model's verdict stands with the data check passing."""
    model = load_plant(_library("beam_pinned_5modes"))
    data = load_plant(_library("frd_beam_measured"))
    r = certify(replace(model, frd=data.frd))
    assert r.verdict == "strictly_ni"
    sc = r.frd["scatter"]
    assert sc["worst"] is None and sc["min_lambda"] > 0
    assert sc["relative_scatter_median"] < 1e-10
    assert r.check(DATA_CHECK).passed
    np.testing.assert_allclose(data.frd.response, freqresp(model.ss, data.frd.omega_rad_s), rtol=1e-9, atol=0)


def test_frd_only_says_no_noise_level_is_known():
    true = modal_plant([100.0, 700.0], [0.02, 0.01], PHI, PHI * np.array([1.0, -1.0]))
    r = certify(Plant(name="frd", frd=FrequencyData(W, freqresp(true, W), "synthetic")))
    assert r.verdict == "not_ni" and r.frd["scatter"] is None
    assert any("noise level is unknown" in n for n in r.notes)


def _library(name: str) -> Path:
    import higs_cli

    return Path(higs_cli.__file__).parent / "data" / "plants" / f"{name}.yaml"


def _higs(*args, cwd):
    return subprocess.run([sys.executable, "-m", "higs_cli", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=600)


@pytest.mark.parametrize("noisy", [False, True])
def test_fit_then_certify_then_design(tmp_path, noisy):
    """`higs fit -o M.yaml`, `higs certify M.yaml`, `higs design M.yaml -o c.yaml` all exit 0, on the
    bundled data and on the same data with 1 % complex noise (which put points below 0)."""
    plant = "frd_beam_measured"
    if noisy:
        src = _library(plant).parent / "data" / "frd_beam_measured.csv"
        d = np.loadtxt(src, delimiter=",", skiprows=1)
        G = (d[:, 1] + 1j * d[:, 2]) * (1 + _noise(d.shape[0], 0.01, 7))
        assert np.sum(G.imag > 0) > 10  # lambda = -2 Im G < 0 at these points
        np.savetxt(tmp_path / "noisy.csv", np.c_[d[:, 0], G.real, G.imag], delimiter=",",
                   header="frequency,G11_re,G11_im", comments="")
        (tmp_path / "noisy.yaml").write_text("name: beam_noisy\nfrd:\n  file: noisy.csv\n  frequency_unit: Hz\n")
        plant = "noisy.yaml"
    for args in (("fit", plant, "-o", "M.yaml", "-q"), ("certify", "M.yaml"), ("design", "M.yaml", "-o", "c.yaml")):
        p = _higs(*args, cwd=tmp_path)
        assert p.returncode == 0, (args, p.stdout[-2000:], p.stderr[-2000:])
        if args[0] == "certify" and noisy:
            assert "within the data's scatter" in p.stdout
    assert (tmp_path / "c.yaml").exists()
