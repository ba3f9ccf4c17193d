"""HIGS describing function: closed form vs the exactly simulated continuous element."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from higs_cli.freq import element as E

K_H, OMEGA_H = 0.7, 1234.5
RATIOS = np.logspace(-2, 3, 26)  # k_h w / omega_h from 0.01 to 1000


def test_real_form_matches_published_complex_form():
    w = RATIOS * OMEGA_H / K_H
    D = E.describing_function(K_H, OMEGA_H, w)
    Dc = E.describing_function_complex_form(K_H, OMEGA_H, w)
    assert np.max(np.abs(D - Dc) / np.abs(D)) < 1e-12


def test_closed_form_matches_simulated_first_harmonic():
    # start mid-wave with a state inside the sector: the transient must be gone a period later
    w = RATIOS * OMEGA_H / K_H
    theta0 = 0.4
    H = E.element_harmonics_sim(K_H, OMEGA_H, w, (1,), theta0=theta0, x0=0.3 * K_H * np.sin(theta0))
    D = E.describing_function(K_H, OMEGA_H, w)
    assert np.max(np.abs(H[:, 0] - D) / np.abs(D)) < 1e-6


def test_simulation_keeps_the_sector_and_switches_at_gamma():
    # u lies between 0 and k_h e everywhere; the switch sits at gamma = 2 atan(k_h w / omega_h)
    ratio = 1.7
    r = K_H / ratio
    resp = E._simulate(K_H, r, E._Sine, 0.0, 2 * np.pi, 0.0)
    th = np.linspace(0, 2 * np.pi, 20001)
    u, e = resp.value(th), np.sin(th)
    assert np.all(u * e >= -1e-15) and np.all(u * u <= K_H * u * e + 1e-15)
    gamma = 2 * np.arctan(ratio)
    assert resp.ta[1] == pytest.approx(gamma, abs=1e-13) and resp.gain[1]
    assert resp.ta[2] == pytest.approx(np.pi, abs=1e-13) and not resp.gain[2]


def test_low_and_high_frequency_limits():
    D_low = E.describing_function(K_H, OMEGA_H, np.array([0.0, 1e-8, 1e-4]))
    assert np.allclose(D_low, K_H, rtol=1e-9, atol=0)
    w = 1e7 * OMEGA_H / K_H
    D_high = E.describing_function(K_H, OMEGA_H, w) * w / OMEGA_H
    assert abs(D_high) == pytest.approx(1.619, abs=5e-4)
    assert abs(D_high) == pytest.approx(np.hypot(1, 4 / np.pi), rel=1e-6)
    assert np.degrees(np.angle(D_high)) == pytest.approx(-38.146, abs=1e-3)
    assert E.CLEGG_PHASE_DEG == pytest.approx(-38.146, abs=1e-3)


def test_low_frequency_series_is_continuous_with_the_direct_form():
    t = np.array([0.0499999, 0.0500001])  # both sides of the series threshold
    D = E.describing_function(1.0, 1.0, t)
    Dc = E.describing_function_complex_form(1.0, 1.0, t)
    assert np.max(np.abs(D.imag - Dc.imag) / np.abs(Dc.imag)) < 1e-9
    # tiny frequencies: Im D ~ -(4/3) k t^2 / pi (series), where the complex form loses all digits
    D_tiny = E.describing_function(2.0, 1.0, np.array([1e-9]))
    assert D_tiny.imag[0] == pytest.approx(-(4 / 3) * 2.0 * (2e-9) ** 2 / np.pi, rel=1e-9)


def test_phase_monotone_and_im_negative():
    w = np.logspace(-4, 6, 5001) * OMEGA_H / K_H
    D = E.describing_function(K_H, OMEGA_H, w)
    ph = np.angle(D)
    assert np.all(np.diff(ph) < 0)
    assert np.all(D.imag < 0) and np.all(D.real > 0)
    assert ph[-1] > np.radians(-38.146 - 1e-3)


@settings(max_examples=60, deadline=None)
@given(st.floats(1e-3, 1e3), st.floats(1e-2, 1e6), st.floats(1e-3, 1e7))
def test_property_im_negative_and_forms_agree(k, wh, w):
    D = E.describing_function(k, wh, np.array([w]))[0]
    assert D.imag < 0 and D.real > 0
    ratio = k * w / wh  # the complex form cancels at both ends: ~eps/ratio^2 low, ~eps*ratio high
    tol = 1e-12 * (1 + ratio + 1 / ratio ** 2)
    assert abs(D - E.describing_function_complex_form(k, wh, w)) <= tol * abs(D)


def test_hosidf_matches_fft_of_simulated_output():
    ratios = np.array([0.05, 0.5, 1.0, 3.0, 5.0, 20.0, 200.0])
    N = 2 ** 16
    th = 2 * np.pi * np.arange(N) / N
    for ratio in ratios:
        w = ratio * OMEGA_H / K_H
        resp = E._simulate(K_H, OMEGA_H / w, E._Sine, 0.0, 4 * np.pi, 0.0)
        u = resp.value(th + 2 * np.pi)  # second period: periodic steady state
        U = np.fft.rfft(u) / N
        H1 = E.describing_function(K_H, OMEGA_H, w)
        for n in (1, 3, 5, 7):
            fft_n = 2j * U[n] * 1  # u = b sin + a cos  ->  U[n] = (a - j b)/2,  H = b + j a = 2j U[n]
            closed = E.hosidf(K_H, OMEGA_H, w, n)
            assert abs(fft_n - closed) < 1e-6 * abs(H1), (ratio, n)
        for n in (2, 4, 6):
            assert abs(U[n]) < 1e-9 * abs(H1)
            assert E.hosidf(K_H, OMEGA_H, w, n) == 0


def test_hosidf_matches_exact_projection():
    w = RATIOS * OMEGA_H / K_H
    H = E.element_harmonics_sim(K_H, OMEGA_H, w, (1, 3, 5, 7))
    D = E.describing_function(K_H, OMEGA_H, w)
    for j, n in enumerate((3, 5, 7)):
        assert np.max(np.abs(H[:, j + 1] - E.hosidf(K_H, OMEGA_H, w, n)) / np.abs(D)) < 1e-9
    assert np.array_equal(E.hosidf(K_H, OMEGA_H, w, 1), D)


def test_third_harmonic_ratio_peaks_near_028_around_5():
    ratio = np.logspace(-1, 2, 3001)
    w = ratio * OMEGA_H / K_H
    q = np.abs(E.hosidf(K_H, OMEGA_H, w, 3)) / np.abs(E.describing_function(K_H, OMEGA_H, w))
    j = int(np.argmax(q))
    assert q[j] == pytest.approx(0.28, abs=0.01)
    assert 3.0 < ratio[j] < 8.0


def test_multi_df_is_the_diagonal_of_single_dfs():
    w = np.array([10.0, 1e3, 1e5])
    M = E.multi_df([0.5, 0.6], [100.0, 2000.0], w)
    assert M.shape == (3, 2, 2)
    assert np.all(M[:, 0, 1] == 0) and np.all(M[:, 1, 0] == 0)
    assert np.array_equal(M[:, 1, 1], E.describing_function(0.6, 2000.0, w))


def test_omega_h_zero_gives_zero_output():
    # the integrator never moves: u = 0 in simulation and in the closed form
    assert E.describing_function(1.0, 0.0, np.array([5.0]))[0] == 0
    H = E.element_harmonics_sim(1.0, 0.0, [5.0], (1,))
    assert abs(H[0, 0]) < 1e-15


def test_bad_parameters_raise():
    with pytest.raises(ValueError):
        E.describing_function(0.0, 1.0, 1.0)
    with pytest.raises(ValueError):
        E.describing_function(1.0, -1.0, 1.0)
    with pytest.raises(ValueError):
        E.hosidf(1.0, 1.0, 1.0, 0)
