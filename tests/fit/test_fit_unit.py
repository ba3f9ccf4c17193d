"""Unit tests of higs_cli.fit: vector fitting, the NI modal fit, the kyp fit, errors.

Every numerical check compares with something independent of the fit: the true model's poles
(eigenvalues of its A), the closed-form nearest PSD matrix, a second realization formula,
certify's exact frequency test and a dense scan of lambda_min(j(G - G*)).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent))
from unit_helpers import band_of, noisy_frd, true_modes  # noqa: E402

from higs_cli.errors import InputError, NegativeResult
from higs_cli.fit import FitPole, FitResult, fit_frd
from higs_cli.fit.modal import ModalModel, evaluate, fit_modal_residues, psd_clip, to_state_space
from higs_cli.fit.vf import initial_poles, split_poles, vector_fit
from higs_cli.io.files import load_plant
from higs_cli.lti import freqresp
from higs_cli.lti.models import modal_plant, random_collocated_modal
from higs_cli.plant import FrequencyData


def _lam_min(G: np.ndarray) -> np.ndarray:
    H = 1j * (G - np.conj(np.swapaxes(G, 1, 2)))
    return np.linalg.eigvalsh(0.5 * (H + np.conj(np.swapaxes(H, 1, 2))))[:, 0]


# ------------------------------------------------------------------ vector fitting
def test_vf_recovers_the_true_poles_of_noise_free_data():
    ss = random_collocated_modal(np.random.default_rng(7), 4, 2, omega_range=(10, 1e3), zeta_range=(0.005, 0.05))
    w = band_of(ss, 400)
    G = freqresp(ss, w)
    vf = vector_fit(w, G, initial_poles(w[0], w[-1], 4), weight=1 / np.linalg.norm(G, axis=(1, 2)))
    upper, real = split_poles(vf.poles)
    truth = np.sort_complex(np.linalg.eigvals(ss.A)[np.linalg.eigvals(ss.A).imag > 0])
    got = np.sort_complex(upper)
    assert real.size == 0 and got.size == truth.size
    assert np.max(np.abs(got - truth) / np.abs(truth)) < 1e-8
    assert vf.rms_rel < 1e-8


def test_vf_reflects_unstable_poles():
    # data of a stable plant, started from unstable poles: every relocated pole is stable
    ss = modal_plant([50.0, 300.0], [0.02, 0.01], np.array([[1.0, 0.7]]))
    w = band_of(ss, 300)
    G = freqresp(ss, w)
    p0 = -initial_poles(w[0], w[-1], 2).real + 1j * initial_poles(w[0], w[-1], 2).imag
    vf = vector_fit(w, G, p0, weight=1 / np.abs(G[:, 0, 0]))
    assert np.all(vf.poles.real < 0)


# ------------------------------------------------------------------ the modal NI fit
def test_psd_clip_is_the_nearest_psd_matrix():
    rng = np.random.default_rng(3)
    M = rng.normal(size=(4, 4))
    M = M + M.T
    P = psd_clip(M)
    assert np.linalg.eigvalsh(P)[0] >= -1e-12 * np.linalg.norm(M)
    lam = np.linalg.eigvalsh(M)
    # closed form: the distance is the norm of the negative eigenvalues
    assert np.isclose(np.linalg.norm(M - P), np.linalg.norm(lam[lam < 0]), rtol=1e-10)
    for _ in range(20):
        Q = rng.normal(size=(4, 4))
        assert np.linalg.norm(M - Q @ Q.T) >= np.linalg.norm(M - P) - 1e-12


def test_realization_matches_the_modal_formula():
    m = ModalModel(freq=np.array([30.0, 200.0]), zeta=np.array([0.01, 0.0]),
                   R_modes=np.array([[[2.0, 1.0], [1.0, 1.0]], [[1.0, 0.0], [0.0, 0.0]]]),
                   real=np.array([500.0]), R_real=np.array([[[0.5, 0.2], [0.2, 0.1]]]),
                   rigid=np.array([[1.0, 0.0], [0.0, 0.0]]), D=np.zeros((2, 2)))
    ss = to_state_space(m)
    w = np.geomspace(1, 1e4, 300)
    w = w[np.abs(w - 200.0) > 1e-3]
    assert ss.n_states == 2 * 2 + 2 * 1 + 2 + 2  # ranks 2, 1 | real rank 2 | rigid rank 1
    np.testing.assert_allclose(freqresp(ss, w), evaluate(m, w), rtol=1e-9, atol=1e-12)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), p=st.integers(1, 2))
def test_modal_fit_is_ni_whatever_the_data(seed, p):
    """Random complex data (not NI at all): the fitted model is still NI, by a dense scan and certify."""
    from higs_cli.ni import certify
    from higs_cli.plant import Plant

    rng = np.random.default_rng(seed)
    w = np.geomspace(1, 1e3, 120)
    H = rng.normal(size=(w.size, p, p)) + 1j * rng.normal(size=(w.size, p, p))
    model = ModalModel(freq=np.array([5.0, 40.0, 300.0]), zeta=np.array([0.02, 0.05, 0.01]),
                       R_modes=np.zeros((3, p, p)), real=np.array([20.0]), R_real=np.zeros((1, p, p)),
                       rigid=None, D=np.zeros((p, p)))
    fit = fit_modal_residues(w, H, np.ones(w.size), model)
    for R in list(fit.R_modes) + list(fit.R_real):
        assert np.array_equal(R, R.T) and np.linalg.eigvalsh(R)[0] >= -1e-14 * max(np.abs(R).max(), 1e-300)
    if not any(np.any(R != 0) for R in list(fit.R_modes) + list(fit.R_real)):
        return
    ss = to_state_space(fit)
    wd = np.geomspace(0.1, 1e4, 3000)
    G = freqresp(ss, wd)
    assert np.all(_lam_min(G) >= -1e-10 * np.linalg.norm(G, axis=(1, 2)))
    assert certify(Plant(name="fit", ss=ss)).verdict in ("ni", "strictly_ni")


def test_round_trip_chain_with_noise_against_the_true_model():
    ss = load_plant("chain3_mimo_2x2").ss
    noise = 0.01
    res = fit_frd(noisy_frd(ss, band_of(ss, 500), noise, seed=11))
    assert isinstance(res, FitResult) and res.method == "modal"
    assert res.certify.verdict in ("ni", "strictly_ni")
    wn, zeta = true_modes(ss)
    modes = [p for p in res.poles if p.kind == "mode"]
    assert len(modes) == wn.size
    for p, w0, z0 in zip(modes, wn, zeta):
        assert isinstance(p, FitPole)
        assert abs(p.freq_rad_s - w0) / w0 < 5e-3 and abs(p.zeta - z0) / z0 < 0.2
    assert res.misfit["median_rel"] <= 2 * noise
    assert set(res.misfit["per_channel"]) == {"G11", "G12", "G21", "G22"}
    assert res.data_not_ni_bands == []
    d = res.to_dict()
    assert set(d) >= {"model_file", "method", "order", "poles", "misfit", "data_not_ni_bands", "certify"}
    assert d["model_file"] is None and d["certify"]["verdict"] == res.certify.verdict


def test_rigid_body_data_get_a_double_pole_at_the_origin():
    ss = load_plant("free_mass_flexible").ss
    res = fit_frd(noisy_frd(ss, band_of(ss, 400), 0.01, seed=2))
    kinds = [p.kind for p in res.poles]
    assert "rigid_body" in kinds
    lam = np.linalg.eigvals(res.plant.ss.A)
    assert np.sum(np.abs(lam) < 1e-9) == 2  # the double pole at the origin, like the true model's
    wn, _ = true_modes(ss)
    flex = [p for p in res.poles if p.kind == "mode"]
    assert len(flex) == 1 and abs(flex[0].freq_rad_s - wn[-1]) / wn[-1] < 5e-3
    assert res.certify.verdict in ("ni", "strictly_ni")


def test_lossless_data_get_a_mode_on_the_axis():
    ss = load_plant("undamped_oscillator").ss
    w0 = float(np.sqrt(-np.linalg.eigvals(ss.A)[0].real ** 2 + abs(np.linalg.eigvals(ss.A)[0]) ** 2))
    w = np.geomspace(w0 / 5, w0 * 5, 400)
    w = w[np.abs(w - w0) > 1e-4 * w0]
    res = fit_frd(noisy_frd(ss, w, 0.01, seed=5))
    (p,) = res.poles
    assert p.zeta == 0.0 and abs(p.freq_rad_s - w0) / w0 < 1e-3
    assert res.certify.verdict == "ni"


def test_non_collocated_data_give_an_ni_model_and_name_the_band():
    from higs_cli.ni import certify
    from higs_cli.plant import Plant

    ss = load_plant("noncollocated_chain2").ss
    w = band_of(ss, 500)
    res = fit_frd(noisy_frd(ss, w, 0.01, seed=9))
    assert res.certify.verdict in ("ni", "strictly_ni")
    truth = [b for b in certify(Plant(name="true", ss=ss)).violation_bands if b.source == "model"]
    assert truth and res.data_not_ni_bands
    lo_true = max(truth[0].lo_rad_s, w[0])
    band = res.data_not_ni_bands[0]
    assert abs(band["lo_rad_s"] - lo_true) / lo_true < 0.1
    assert band["misfit_ni_median"] > band["misfit_unconstrained_median"]


def test_kyp_fit_is_certified_and_fits():
    ss = load_plant("chain3_mimo_2x2").ss
    res = fit_frd(noisy_frd(ss, band_of(ss, 400), 0.01, seed=4), modes=3, method="kyp")
    assert res.method == "kyp" and res.certify.verdict in ("ni", "strictly_ni")
    assert res.misfit["median_rel"] <= 0.02


def test_kyp_repair_makes_the_lyapunov_inequality_hold():
    from higs_cli.fit.kyp import repair

    A = np.array([[0.0, 1.0], [-100.0, -0.2]])
    P = np.eye(2)  # A is far from normal: A^T + A is indefinite
    assert np.linalg.eigvalsh(A.T @ P + P @ A)[-1] > 0
    P2, notes = repair(A, P)
    assert np.linalg.eigvalsh(A.T @ P2 + P2 @ A)[-1] <= 1e-12 * np.linalg.norm(P2) and np.linalg.eigvalsh(P2)[0] > 0
    assert len(notes) == 2


# ------------------------------------------------------------------ bad input
def _frd(points: int = 50, p: int = 1, m: int = 1) -> FrequencyData:
    w = np.geomspace(1, 100, points)
    ss = random_collocated_modal(np.random.default_rng(0), 2, max(p, m))
    G = freqresp(ss, w)[:, :p, :m]
    return FrequencyData(w, G, "data.csv")


def test_too_few_points_band_outside_and_non_square_are_input_errors():
    with pytest.raises(InputError, match="points"):
        fit_frd(_frd(6), modes=3)
    with pytest.raises(InputError, match="outside the measured data"):
        fit_frd(_frd(), band=(0.1, 50))
    with pytest.raises(InputError, match="square"):
        fit_frd(_frd(p=2, m=1))
    with pytest.raises(InputError, match="method"):
        fit_frd(_frd(), method="loewner")


def test_single_integrator_data_are_refused_in_one_line():
    w = np.geomspace(1, 100, 100)
    G = (1 / (1j * w))[:, None, None]
    with pytest.raises(NegativeResult) as exc:
        fit_frd(FrequencyData(w, G, "integrator.csv"))
    assert "\n" not in str(exc.value) and "1/w" in str(exc.value)
