"""Sampled HIGS describing function: brute-force steady state and first-order convergence."""

from __future__ import annotations

import numpy as np
import pytest

from higs_cli.freq import element as E


def brute_force_df(k, wh, w, fs, periods=400, skip=3):
    """Plain long simulation of x_{k+1} = clip(x_k + T wh e_k, 0, k e_{k+1}) from a nonzero state.

    The first harmonic is a least-squares fit over whole periods after the transient, with a
    Hann weight against leakage of the aliased harmonics.
    """
    T = 1 / fs
    n = int(np.ceil((periods + skip) * 2 * np.pi / (w * T))) + 2
    th = w * T * np.arange(n) + 0.123  # incommensurate start phase
    e = np.sin(th)
    u = np.empty(n)
    x = 0.5 * k * e[0]
    for i in range(n):
        u[i] = x
        if i + 1 < n:
            v = x + T * wh * e[i]
            lo, hi = sorted((0.0, k * e[i + 1]))
            x = min(max(v, lo), hi)
    keep = th >= th[0] + 2 * np.pi * skip
    thk, uk = th[keep], u[keep]
    m = int(np.floor((thk[-1] - thk[0]) / (2 * np.pi) * 2 * np.pi / (w * T)))
    thk, uk = thk[:m], uk[:m]
    wgt = np.sin(np.pi * np.arange(m) / m) ** 2
    A = np.stack([np.sin(thk), np.cos(thk)], axis=1) * np.sqrt(wgt)[:, None]
    b, a = np.linalg.lstsq(A, uk * np.sqrt(wgt), rcond=None)[0]
    return b + 1j * a


@pytest.mark.parametrize("ratio,spp", [(1.0, 23.7), (5.0, 61.3), (0.3, 140.9)])
def test_phase_average_matches_long_simulation(ratio, spp):
    fs, k = 1000.0, 0.8
    w = 2 * np.pi * fs / spp
    wh = k * w / ratio
    Ds = E.sampled_df(k, wh, w, fs, n_phase=4096)
    ref = brute_force_df(k, wh, w, fs)
    assert abs(Ds - ref) < 1e-4 * abs(ref)  # leakage-limited reference; |Ds - D| is 1e-2..1e-1
    D = E.describing_function(k, wh, w)
    assert abs(Ds - D) > 50 * abs(Ds - ref)
    assert abs(E.sampled_df(k, wh, w, fs) - Ds) < 1e-6 * abs(Ds)  # default n_phase is converged


def test_first_order_convergence_to_continuous_df():
    k, wh, w = 1.0, 1000.0, 1000.0  # k_h w / omega_h = 1
    D = E.describing_function(k, wh, w)
    spp = np.array([50.0, 100.0, 200.0, 400.0, 800.0, 1600.0])
    fs = spp * w / (2 * np.pi)
    err = np.array([abs(E.sampled_df(k, wh, w, f)[()] - D) / abs(D) for f in fs])
    slope = np.polyfit(np.log(spp), np.log(err), 1)[0]
    assert slope == pytest.approx(-1.0, abs=0.05)
    # relative error ~ 2.2-2.3 / (samples per period) (docs/theory.md §6)
    assert np.all((err * spp > 2.0) & (err * spp < 2.5))


def test_theory_figures_at_80_khz():
    # docs/theory.md §6: 0.28% / -0.11 deg for k_h w/omega_h = 1 and 1.3% / -0.43 deg at 5, at 80 kHz.
    # They are reproduced with omega_h fixed and the input at 100 Hz (ratio 1) and 500 Hz (ratio 5).
    k, fs = 1.0, 80000.0
    wh = k * 2 * np.pi * 100.0
    for f, rel_pct, dphase in ((100.0, 0.28, -0.11), (500.0, 1.3, -0.43)):
        w = 2 * np.pi * f
        Ds, D = E.sampled_df(k, wh, w, fs)[()], E.describing_function(k, wh, w)
        assert 100 * abs(Ds - D) / abs(D) == pytest.approx(rel_pct, abs=0.05)
        assert np.degrees(np.angle(Ds / D)) == pytest.approx(dphase, abs=0.01)


def test_above_nyquist_is_nan_and_shape_kept():
    out = E.sampled_df(1.0, 10.0, np.array([[1.0, 2 * np.pi * 600]]), 1000.0)
    assert out.shape == (1, 2) and np.isfinite(out[0, 0]) and np.isnan(out[0, 1])
