"""Mixed NI / small-gain heuristic on certify's violation bands: closed forms, brute force, MEMS."""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from typer.testing import CliRunner

from higs_cli.lti import freqresp
from higs_cli.plant import FrequencyData, Plant, StateSpace
from higs_cli.synthesis import DesignOptions
from higs_cli.synthesis import design_controller as design
from higs_cli.synthesis.small_gain import NOTE, higs_gain_bound, small_gain_bands, sup_sigma_frd, sup_sigma_model
from tests.conftest import PLANTS

SPILLOVER_FILE = PLANTS / "spillover_hf.yaml"


def ss1(A, B, C, D):
    return StateSpace(*(np.atleast_2d(np.asarray(M, float)) for M in (A, B, C, D)))


def first_order(a):
    return ss1([[-a]], [[1.0]], [[1.0]], [[0.0]])  # 1/(s+a)


def mode(zeta, w0):
    return ss1([[0.0, 1.0], [-w0 ** 2, -2 * zeta * w0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])


def brute_sup(ss, w):
    s = np.linalg.svd(freqresp(ss, w), compute_uv=False)[:, 0]
    return float(np.max(s))


@pytest.mark.parametrize("a,lo,hi", [(3.0, 0.5, 40.0), (3.0, 0.0, 10.0), (0.2, 7.0, None)])
def test_first_order_sup_is_at_the_band_start(a, lo, hi):
    sup, at = sup_sigma_model(first_order(a), lo, hi)
    assert sup == pytest.approx(1 / math.hypot(lo, a), rel=1e-12)
    assert at == pytest.approx(lo, abs=1e-12)


@pytest.mark.parametrize("zeta,w0", [(1e-4, 1e3), (3e-3, 2.5e4), (0.05, 10.0), (0.3, 1.0)])
def test_lightly_damped_peak_inside_band(zeta, w0):
    peak = 1 / (2 * zeta * w0 ** 2 * math.sqrt(1 - zeta ** 2))
    w_peak = w0 * math.sqrt(1 - 2 * zeta ** 2)
    sup, at = sup_sigma_model(mode(zeta, w0), 0.3 * w0, 4 * w0)
    assert sup == pytest.approx(peak, rel=1e-6)
    assert at == pytest.approx(w_peak, rel=1e-4)
    # an infinite band containing the peak gives the same sup
    assert sup_sigma_model(mode(zeta, w0), 0.3 * w0, None)[0] == pytest.approx(peak, rel=1e-6)


def test_infinite_band_sup_is_the_feedthrough_limit():
    # s/(s+1) = 1 - 1/(s+1): |G| = w/sqrt(1+w^2) rises to sigma(D) = 1 as w -> inf
    sup, at = sup_sigma_model(ss1([[-1.0]], [[1.0]], [[-1.0]], [[1.0]]), 1.0, None)
    assert sup == 1.0 and at is None


def test_gain_bound_and_frd_points():
    assert higs_gain_bound("multi_higs", (0.3, 0.7)) == 0.7
    assert higs_gain_bound("cascade_higs", (2.0, 3.0)) == 6.0
    # FRD: rotated diag(s1, s2) has sigma_max = max(s1, s2); only points inside the band count
    w = np.array([1.0, 2.0, 3.0, 4.0])
    c, s = math.cos(0.4), math.sin(0.4)
    R = np.array([[c, -s], [s, c]])
    resp = np.stack([R @ np.diag([v, 0.1]) @ R.T * 1j for v in (9.0, 0.5, 0.8, 0.2)])
    sup, at = sup_sigma_frd(w, resp, 1.5, None)
    assert sup == pytest.approx(0.8, rel=1e-12) and at == 3.0
    assert math.isnan(sup_sigma_frd(w, resp, 5.0, 6.0)[0])
    plant = Plant(name="frd", frd=FrequencyData(w, resp))
    band = SimpleNamespace(lo_rad_s=1.5, hi_rad_s=3.5)
    (r,) = small_gain_bands(plant, [band], 2.0)
    assert r.source == "frd" and r.loop_gain == pytest.approx(1.6) and not r.below_one


@pytest.fixture(scope="module")
def mems_result(mems_plant):
    return design(mems_plant, DesignOptions())


def test_mems_bands_below_one_and_match_brute_force(mems_plant, mems_result):
    r = mems_result
    assert r.certify_verdict == "ni_within_precision"
    sg = r.small_gain
    assert len(sg) == 2
    k = max(r.controller.k_h)
    for b in sg:
        assert b.below_one and b.loop_gain < 1
        assert b.loop_gain == pytest.approx(k * b.sup_sigma, rel=1e-14)
    ss = mems_plant.ss
    low, high = sorted(sg, key=lambda b: b.lo_rad_s)
    assert high.hi_rad_s is None
    top = float(np.max(np.abs(np.linalg.eigvals(ss.A))))
    ref_high = max(brute_sup(ss, np.geomspace(high.lo_rad_s, 1e4 * top, 100_000)),
                   float(np.linalg.norm(ss.D, 2)))
    assert high.sup_sigma == pytest.approx(ref_high, rel=1e-6)
    ref_low = brute_sup(ss, np.linspace(0.0, low.hi_rad_s, 100_000))
    assert low.sup_sigma == pytest.approx(ref_low, rel=1e-6)
    d = r.to_dict()["small_gain"]
    assert d["note"] == NOTE and len(d["bands"]) == 2 and d["bands"][1]["hi_rad_s"] is None


def test_spillover_wrong_sign_mode_band_is_reported():
    from higs_cli.io.files import load_plant

    plant = load_plant(SPILLOVER_FILE)
    r = design(plant, replace(DesignOptions(), force=True))
    # the omega_h-free loop certificate refuses the forced gains; the fixed-omega_h one holds at the
    # delivered omega_h (exact runs of this loop decay by 1e-33 over 16 s: issue 26 report)
    assert r.guarantee == "loop_continuous_fixed_omega_h" and r.loop_check.fixed_omega_h
    w_mode = 2 * math.pi * 1500
    (b,) = [b for b in r.small_gain if b.lo_rad_s < w_mode < (b.hi_rad_s or math.inf)]
    assert b.at_rad_s == pytest.approx(w_mode, rel=0.01)
    # the band runs to infinity (the 1/w^3 term is negative): brute force over a log grid up to
    # 1e3 x the largest pole, plus a fine window on the mode
    hi = b.hi_rad_s if b.hi_rad_s is not None else 1e3 * np.abs(np.linalg.eigvals(plant.ss.A)).max()
    w = np.concatenate([np.geomspace(b.lo_rad_s, hi, 100_000), np.linspace(0.98, 1.02, 100_000) * w_mode])
    assert b.sup_sigma == pytest.approx(brute_sup(plant.ss, w), rel=1e-6)
    assert b.loop_gain == pytest.approx(r.controller.k_h[0] * b.sup_sigma, rel=1e-14)


def test_cli_prints_one_line_per_band():
    from higs_cli.cli.app import app

    res = CliRunner().invoke(app, ["design", str(SPILLOVER_FILE), "--force"], terminal_width=400)
    assert res.exit_code == 0, res.output
    lines = [ln for ln in res.stdout.splitlines() if ln.strip().startswith("band ")]
    assert len(lines) == 1 and "k_max sup sigma_max(G)" in lines[0] and "not a proof" in res.stdout
