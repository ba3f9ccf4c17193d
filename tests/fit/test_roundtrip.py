"""Round trips through `higs fit`: FRD sampled from a TRUE model, 1 % noise, fit, compare with the truth.

Truth always comes from the true model (``frd_cases``), never from the fit: its poles, its noise-free
response, and its own lambda_min(j(G - G^*)) for the bands where the data are not NI. The checks
and the cached fits are in ``roundtrip_helpers``; the pole oracles in test_pole_oracles.py.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import frd_cases as F  # noqa: E402
from roundtrip_helpers import (  # noqa: E402
    NI_VERDICTS,
    ROUND_TRIP,
    SIGMA,
    assert_bands_named,
    assert_modes_match,
    assert_ni_model,
    case,
    fitted,
    model_modes,
    point_misfit,
    relative_misfit,
)

from higs_cli.errors import InputError  # noqa: E402
from higs_cli.fit import FitPole, fit_frd  # noqa: E402


# ------------------------------------------------------------------ 1. round trips
def test_mems_nearby_model_is_ni_and_near_the_printed_one():
    from higs_cli.ni import certify
    from higs_cli.plant import Plant

    ni = F.mems_nearby_ni()
    assert certify(Plant(name="mems_nearby_ni", ss=ni)).verdict == "strictly_ni"
    c = case("mems_nearby_ni")
    printed = F.response(F.library_model("mems_2dof"), c.omega)
    dist = np.linalg.norm(c.clean - printed, axis=(1, 2)) / np.linalg.norm(printed, axis=(1, 2))
    assert dist.max() < 1e-3  # the printed model's skew G(0) part and CB term, both ~1e-4 effects
    # the printed model violates NI below 30 rad/s and above 3.5e5 rad/s (outside the data); this one not
    far = np.array([1.0, 10.0, 1e6, 1e7])
    assert np.all(F.lam_min(F.response(F.library_model("mems_2dof"), far)) < 0)
    assert np.all(F.lam_min(F.response(ni, far)) >= 0)


@pytest.mark.parametrize("name", ROUND_TRIP)
def test_round_trip(name):
    c = case(name)
    res = fitted(name)
    assert_ni_model(res)
    # the model's own poles match the truth; its pole list says the same and has one entry per mode
    assert_modes_match(list(c.modes), model_modes(res))
    listed = [(p.freq_rad_s, p.zeta) for p in res.poles if p.freq_rad_s > 0 and p.zeta < 1]
    assert len(listed) == len(c.modes)
    assert [p.freq_rad_s for p in res.poles] == sorted(p.freq_rad_s for p in res.poles)
    assert all(isinstance(p, FitPole) for p in res.poles)
    assert_modes_match(model_modes(res), listed, dw=1e-6, dz=1e-4, what="pole list vs model")
    # misfit against the noise-free truth and against the noisy data, entry by entry and per point
    Gm = F.response(res.plant.ss, c.omega)
    clean, noisy = relative_misfit(Gm, c.clean), relative_misfit(Gm, c.noisy)
    for ref, entrywise in ((c.clean, clean), (c.noisy, noisy)):
        assert np.median(entrywise) <= 2 * SIGMA, np.median(entrywise)
        assert np.median(point_misfit(Gm, ref)) <= 2 * SIGMA
    # what the fit reports is the misfit against its data: per point ||dG||_F / ||G||_F (its stated
    # definition), per channel entry by entry
    assert res.misfit["median_rel"] == pytest.approx(np.median(point_misfit(Gm, c.noisy)), rel=1e-3)
    assert res.misfit["max_rel"] == pytest.approx(point_misfit(Gm, c.noisy).max(), rel=1e-3)
    p, m = c.clean.shape[1:]
    chans = {f"G{i + 1}{j + 1}": (i, j) for i in range(p) for j in range(m)}
    assert set(res.misfit["per_channel"]) == set(chans)
    for key, (i, j) in chans.items():
        assert res.misfit["per_channel"][key]["median_rel"] == pytest.approx(np.median(noisy[:, i, j]), rel=1e-3)
    np.testing.assert_array_equal(res.plant.frd.omega_rad_s, c.omega)
    np.testing.assert_array_equal(res.plant.frd.response, c.noisy)
    # NI data with noise: a band may be reported only where the noise can hide the truth
    assert_bands_named(c, res.data_not_ni_bands, must_exist=False)
    d = res.to_dict()
    assert d["certify"]["verdict"] == res.certify.verdict and d["method"] == "modal"
    assert [q["freq_rad_s"] for q in d["poles"]] == [q.freq_rad_s for q in res.poles]


def test_round_trip_with_the_order_rule():
    """modes=None: the stated rule picks the order; every true mode is still found."""
    name = "chain3_mimo_2x2"
    c = case(name)
    res = fitted(name, None)
    assert_ni_model(res)
    assert_modes_match(list(c.modes), model_modes(res))
    assert np.median(relative_misfit(F.response(res.plant.ss, c.omega), c.clean)) <= 2 * SIGMA
    assert np.median(relative_misfit(F.response(res.plant.ss, c.omega), c.noisy)) <= 2 * SIGMA


def test_round_trip_on_a_band_and_progress_reports():
    """band=(lo, hi): only the data inside are fitted; the three beam modes inside are found."""
    c = case("beam_pinned_5modes")
    calls = []
    lo, hi = 30.0, 800.0  # modes at 62.8, 251, 565 rad/s inside; 1005 and 1571 outside
    res = fit_frd(c.frd(), modes=3, band=(lo, hi), progress=lambda it, total, rms: calls.append((it, total, rms)))
    assert_ni_model(res)
    inside = [m for m in c.modes if lo <= m[0] <= hi]
    assert len(inside) == 3
    assert_modes_match(inside, model_modes(res))
    # (no misfit bound here: the two modes above the band act inside it as a constant, which a
    # 3-mode model with D = 0 cannot absorb; measured 8 % median)
    assert calls and all(isinstance(it, int) and isinstance(tot, int) and 0 <= it <= tot and np.isfinite(r) and r >= 0
                         for it, tot, r in calls), calls[:5]


@pytest.mark.parametrize("name", ["chain3_mimo_2x2"])
def test_round_trip_kyp_method(name):
    """method="kyp" (general residues, NI lemma imposed, re-certified): the same truth, the same bounds."""
    c = case(name)
    res = fit_frd(c.frd(), modes=len(c.modes), method="kyp", name=f"{name}_kyp")
    assert res.method == "kyp"
    assert_ni_model(res)
    assert_modes_match(list(c.modes), model_modes(res))
    Gm = F.response(res.plant.ss, c.omega)
    assert np.median(relative_misfit(Gm, c.clean)) <= 2 * SIGMA
    assert np.median(relative_misfit(Gm, c.noisy)) <= 2 * SIGMA


# ------------------------------------------------------------------ 2. rigid body and lossless data
REFUSAL_WORDS = ("origin", "rigid", "lossless", "axis", "undamped", "integrat")


def _fit_or_refusal(name: str, modes: int | None):
    try:
        return fitted(name, modes)
    except InputError as exc:
        msg = str(exc)
        assert "\n" not in msg and any(k in msg.lower() for k in REFUSAL_WORDS), msg
        return None


def test_rigid_body_data():
    """free_mass_flexible: 1 / (1.25 s^2) at low frequency, and a mode at 44.7 rad/s (zeta 2.2 %)."""
    c = case("free_mass_flexible")
    res = _fit_or_refusal("free_mass_flexible", None)
    if res is None:
        return
    assert res.certify.verdict in NI_VERDICTS, res.certify.summary
    lam = np.linalg.eigvals(res.plant.ss.A)
    # a pole pair below sqrt(SIGMA) w_min changes the data by less than the noise: "at the origin"
    near0 = np.abs(lam) <= np.sqrt(SIGMA) * c.omega[0]
    assert near0.sum() == 2, lam
    assert_modes_match(list(c.modes), F.true_modes(res.plant.ss.A))
    assert np.median(relative_misfit(F.response(res.plant.ss, c.omega), c.clean)) <= 2 * SIGMA
    # the rigid-body gain lim s^2 G(s) = 1 / (m1 + m2) = 0.8, seen at the lowest frequency
    w0 = c.omega[0]
    assert -w0 ** 2 * F.response(res.plant.ss, np.array([w0]))[0, 0, 0].real == pytest.approx(
        -w0 ** 2 * c.clean[0, 0, 0].real, rel=3 * SIGMA)


def test_lossless_data():
    """undamped_oscillator: 1 / (s^2 + w0^2), sampled to within 0.1 % of the pole."""
    c = case("undamped_oscillator")
    res = _fit_or_refusal("undamped_oscillator", 1)
    if res is None:
        return
    assert res.certify.verdict in NI_VERDICTS, res.certify.summary
    (w0, _), = c.modes
    found = F.true_modes(res.plant.ss.A)
    assert len(found) == 1 and abs(found[0][0] - w0) / w0 <= 0.005, found
    # at the nearest sample (0.1 % from the pole) a damping zeta shows as Im/Re ~ zeta / 0.001; the
    # noise hides it only below about SIGMA * 0.001: more is a damping that the data contradict
    delta = np.min(np.abs(c.omega / w0 - 1))
    assert found[0][1] <= 3 * SIGMA * delta, f"zeta {found[0][1]:.3g}: the data show no damping"
    assert np.median(relative_misfit(F.response(res.plant.ss, c.omega), c.noisy)) <= 2 * SIGMA


# ------------------------------------------------------------------ 3. data that are not NI
@pytest.mark.parametrize("name", ["mems_delay", "noncollocated_chain2"])
def test_non_ni_data_give_ni_model_and_named_band(name):
    c = case(name)
    res = fitted(name)
    assert_ni_model(res)
    assert res.data_not_ni_bands, "data are not NI, no band reported"
    assert_bands_named(c, res.data_not_ni_bands, must_exist=True)
