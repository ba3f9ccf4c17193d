"""The bundled MEMS plant: published numbers (docs/theory.md §8) and the within-precision verdict."""

from __future__ import annotations

import dataclasses

import numpy as np

from higs_cli.lti import freqresp
from higs_cli.ni import certify


def test_mems_numbers_match_theory(mems_plant):
    r = certify(mems_plant)
    np.testing.assert_allclose(r.dc_gain, [[1.030925, -0.002415], [-0.002354, 0.892814]], atol=2e-6)
    poles = np.sort_complex(np.linalg.eigvals(mems_plant.ss.A))
    expected = np.sort_complex(np.array([-267.86 + 22996.44j, -267.86 - 22996.44j,
                                         -289.91 + 23075.27j, -289.91 - 23075.27j]))
    np.testing.assert_allclose(poles, expected, atol=0.01)
    q = r.check("CB + B^T C^T >= 0")
    assert not q.passed and abs(q.value - (-4.405)) < 1e-3


def test_mems_verdict_bands_and_causes(mems_plant):
    r = certify(mems_plant)
    assert r.verdict == "ni_within_precision"
    assert len(r.violation_bands) == 2
    dc, hf = r.violation_bands
    assert dc.lo_rad_s == 0.0 and 30.0 < dc.hi_rad_s < 31.0 and "skew G(0)" in dc.cause
    assert hf.hi_rad_s is None and 3.5e5 < hf.lo_rad_s < 3.6e5 and "indefinite CB + B^T C^T" in hf.cause
    # DC value: j(G0 - G0^T) has eigenvalues +-(G0[0,1] - G0[1,0]) (independent closed form)
    G0 = r.dc_gain
    assert abs(dc.worst + abs(G0[0, 1] - G0[1, 0])) < 1e-12
    # the violations sit far outside the resonance band (~23000 rad/s)
    assert dc.hi_rad_s < 23000 / 100 and hf.lo_rad_s > 23000 * 10
    # plain words: the paper's claim and the HIGS design
    text = r.headline + r.summary
    assert "indefinite" in text and "> 0" in text and "HIGS" in text and "nearby" in text


def test_mems_nearby_plant_is_inside_box_and_ni(mems_plant):
    r = certify(mems_plant)
    near, prec = r.nearby, mems_plant.precision
    assert near is not None and r.nearby_distance <= 1.0
    assert np.all(np.abs(near.B - mems_plant.ss.B) <= prec.dB * (1 + 1e-9))
    assert np.all(np.abs(near.C - mems_plant.ss.C) <= prec.dC * (1 + 1e-9))
    np.testing.assert_array_equal(near.A, mems_plant.ss.A)
    # independent second method: dense grid of lambda_min over 8 decades, and the Markov term
    w = np.logspace(-2, 8, 4000)
    G = freqresp(near, w)
    lam = np.linalg.eigvalsh(1j * (G - np.conj(np.swapaxes(G, 1, 2))))[:, 0]
    assert np.all(lam > -1e-13 * np.abs(G).max(axis=(1, 2)))
    Q = near.C @ near.B
    assert np.linalg.eigvalsh(Q + Q.T)[0] > 0
    assert r.nearby_certificate is not None and r.nearby_certificate.verified


def test_mems_exact_data_is_not_ni(mems_plant):
    """Without precision the printed numbers are exact: no tolerance beyond round-off."""
    r = certify(dataclasses.replace(mems_plant, precision=None))
    assert r.verdict == "not_ni"
    assert r.nearby is None
