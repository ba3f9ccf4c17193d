"""Sign-change frequencies against closed forms and independent evaluations."""

from __future__ import annotations

import mpmath as mp
import numpy as np
import pytest

from higs_cli.lti import freqresp
from higs_cli.lti.models import modal_plant
from higs_cli.ni import certify
from higs_cli.plant import Plant


def _closed_form_crossings(k1, z1, w1, k2, z2, w2):
    """Zeros of Im G for G = k1/(s^2+2 z1 w1 s+w1^2) - k2/(s^2+2 z2 w2 s+w2^2), in 50-digit arithmetic.

    Im G(jw) = 0  <=>  a |d2|^2 = b |d1|^2 with a = k1 z1 w1, b = k2 z2 w2, |di|^2 = (wi^2 - x)^2 + 4 zi^2 wi^2 x,
    a quadratic in x = w^2.
    """
    mp.mp.dps = 50
    k1, z1, w1, k2, z2, w2 = map(mp.mpf, (k1, z1, w1, k2, z2, w2))
    a, b = k1 * z1 * w1, k2 * z2 * w2
    A2 = a - b
    A1 = a * (-2 * w2 ** 2 + 4 * z2 ** 2 * w2 ** 2) - b * (-2 * w1 ** 2 + 4 * z1 ** 2 * w1 ** 2)
    A0 = a * w2 ** 4 - b * w1 ** 4
    disc = mp.sqrt(A1 ** 2 - 4 * A2 * A0)
    xs = [(-A1 - disc) / (2 * A2), (-A1 + disc) / (2 * A2)]
    return sorted(float(mp.sqrt(x)) for x in xs if x > 0)


@pytest.mark.parametrize("k1,z1,w1,k2,z2,w2", [
    (1.0, 0.02, 100.0, 0.3, 0.01, 1000.0),
    (2.0, 0.005, 1e3, 0.05, 0.002, 3.2e4),
    (1.0, 0.1, 10.0, 0.8, 0.05, 12.0),
])
def test_siso_two_mode_crossings_closed_form(k1, z1, w1, k2, z2, w2):
    ss = modal_plant([w1, w2], [z1, z2], np.array([[1.0, 1.0]]), np.array([[k1, -k2]]))
    r = certify(Plant(name="two_mode", ss=ss))
    assert r.verdict == "not_ni"
    ref = _closed_form_crossings(k1, z1, w1, k2, z2, w2)
    assert len(ref) >= 1 and len(r.crossings_rad_s) == len(ref)
    for got, exp in zip(r.crossings_rad_s, ref):
        assert abs(got - exp) <= 1e-9 * exp, (got, exp)
    # the band between the crossings holds the wrong-sign mode; with one crossing it reaches infinity,
    # as the 1/w^3 term -(CA^2B + (CA^2B)^T) = 4 (k1 z1 w1 - k2 z2 w2) says
    (band,) = r.violation_bands
    hi = np.inf if band.hi_rad_s is None else band.hi_rad_s
    assert band.lo_rad_s < w2 < hi
    assert (band.hi_rad_s is None) == (k1 * z1 * w1 < k2 * z2 * w2)
    assert "wrong-sign" in band.cause


def test_mems_crossings_are_sign_changes(mems_plant):
    """Each reported crossing separates a negative and a positive lambda_min (lead's freqresp)."""
    r = certify(mems_plant)
    assert len(r.crossings_rad_s) == 2
    lo, hi = r.crossings_rad_s
    assert 30.0 < lo < 31.0 and 3.5e5 < hi < 3.6e5
    for c, below_negative in ((lo, True), (hi, False)):
        w = np.array([c * (1 - 1e-7), c * (1 + 1e-7)])
        G = freqresp(mems_plant.ss, w)
        lam = np.linalg.eigvalsh(1j * (G - np.conj(np.swapaxes(G, 1, 2))))[:, 0]
        assert (lam[0] < 0 < lam[1]) if below_negative else (lam[0] > 0 > lam[1])
