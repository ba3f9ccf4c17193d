"""Measured data: analysis over the measured band only; model/data agreement."""

from __future__ import annotations

import numpy as np

from higs_cli.lti import freqresp
from higs_cli.lti.models import modal_plant
from higs_cli.ni import certify
from higs_cli.plant import FrequencyData, Plant


def _model():
    return modal_plant([100.0, 700.0], [0.02, 0.01], np.array([[1.0, 0.4], [0.3, 1.0]]))


def test_frd_of_ni_model_agrees_and_has_no_bands():
    ss = _model()
    w = np.logspace(1, 4, 300)
    frd = FrequencyData(w, freqresp(ss, w), "synthetic")
    r = certify(Plant(name="both", ss=ss, frd=frd))
    assert r.verdict == "strictly_ni"
    assert r.frd["model_agreement"]["max_rel_error"] < 1e-10
    assert "measured band only" in r.frd["scope"]


def test_frd_only_spillover_band_inside_measured_band():
    """A wrong-sign mode at 5000 rad/s inside the data: the band is found and bounded by the data."""
    ss = modal_plant([100.0, 5000.0], [0.02, 0.02], np.array([[1.0, 1.0]]), np.array([[1.0, -0.5]]))
    w = np.logspace(1, 4.5, 800)
    r = certify(Plant(name="frd", frd=FrequencyData(w, freqresp(ss, w), "synthetic")))
    assert r.verdict == "not_ni"
    assert r.violation_bands and all(b.source == "frd" for b in r.violation_bands)
    b = r.violation_bands[0]
    assert b.lo_rad_s < 5000.0 and (b.hi_rad_s is not None and b.hi_rad_s <= w[-1])
    # the interpolated edge is close to the exact crossing of the model (same plant, exact method)
    exact = certify(Plant(name="m", ss=ss)).crossings_rad_s[0]
    assert abs(b.lo_rad_s - exact) / exact < 0.01
    assert "measured band only" in r.summary


def test_frd_only_ni_says_band_limited():
    ss = _model()
    w = np.logspace(1, 4, 200)
    r = certify(Plant(name="frd", frd=FrequencyData(w, freqresp(ss, w), "synthetic")))
    assert r.verdict == "ni" and "measured band only" in r.summary
    np.testing.assert_allclose(r.dc_gain, freqresp(ss, w[:1])[0].real)
