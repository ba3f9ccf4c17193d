"""The sampled HIGS element against its describing function (docs/theory.md §5 and §6).

The element runs alone: the "plant" is an undamped oscillator with B = 0 whose output is exactly
e = sin(w t) at the samples (ZOH of a rotation), so the HIGS output does not feed back. The first
harmonic of the periodic response is compared with the closed form D(jw) of Deenen et al.
"""

from __future__ import annotations

import numpy as np
import pytest

from higs_cli.controller import Controller
from higs_cli.plant import Implementation, StateSpace
from higs_cli.sim.discrete import simulate_discrete
from higs_cli.sim.scenarios import Scenario


def closed_form_df(k_h: float, omega_h: float, w: float) -> complex:
    """docs/theory.md §5, real form: D = (k/pi)[pi - g + sin g + j(1 + cos g - g cot(g/2))]."""
    g = 2 * np.arctan(k_h * w / omega_h)
    return (k_h / np.pi) * (np.pi - g + np.sin(g) + 1j * (1 + np.cos(g) - g * omega_h / (k_h * w)))


def sampled_df(k_h: float, omega_h: float, f_hz: float, fs: float, periods: int = 6) -> complex:
    w = 2 * np.pi * f_hz
    ss = StateSpace(np.array([[0.0, w], [-w, 0.0]]), np.zeros((2, 1)), np.array([[1.0, 0.0]]), np.zeros((1, 1)))
    sc = Scenario(kind="initial", duration_s=periods / f_hz, x0=(0.0, 1.0))
    tr = simulate_discrete(ss, Controller("higs", (k_h,), (omega_h,)), sc, Implementation(sample_rate_hz=fs))
    nper = round(fs / f_hz)
    s = slice(tr.t.size - 1 - 2 * nper, tr.t.size - 1)  # last two whole periods (steady state)
    t, e, u = tr.t[s], tr.e[s, 0], tr.x_h[s, 0]
    assert np.max(np.abs(e - np.sin(w * t))) < 1e-9   # the input really is the sine
    ph = np.exp(-1j * w * t)
    return complex(np.mean(u * ph) / np.mean(e * ph))


K_H = 0.5
OMEGA_H = 100 * np.pi   # so k_h w / omega_h = 1 at 100 Hz and 5 at 500 Hz


@pytest.mark.parametrize("f_hz, rel_pct, phase_deg", [(100.0, 0.28, -0.11), (500.0, 1.3, -0.43)])
def test_sampled_df_error_at_80khz(f_hz, rel_pct, phase_deg):
    """docs/theory.md §6: 0.28 % / -0.11 deg (k_h w/omega_h = 1) and 1.3 % / -0.43 deg (= 5) at 80 kHz."""
    Ds = sampled_df(K_H, OMEGA_H, f_hz, 80000.0)
    Dc = closed_form_df(K_H, OMEGA_H, 2 * np.pi * f_hz)
    ratio = Ds / Dc
    assert abs(abs(ratio - 1) * 100 - rel_pct) < 0.1 * rel_pct + 0.01
    assert abs(np.degrees(np.angle(ratio)) - phase_deg) < 0.1 * abs(phase_deg) + 0.01


@pytest.mark.parametrize("ratio_kw", [1.0, 5.0])
def test_sampled_df_converges_at_first_order(ratio_kw):
    """Relative DF error ~ 2.3 / (samples per period): it halves when the sample rate doubles."""
    w = ratio_kw * OMEGA_H / K_H
    f = w / (2 * np.pi)
    Dc = closed_form_df(K_H, OMEGA_H, w)
    errs = []
    for n in (100, 200, 400):
        errs.append(abs(sampled_df(K_H, OMEGA_H, f, n * f) / Dc - 1))
    assert 1.9 < errs[0] / errs[1] < 2.1 and 1.9 < errs[1] / errs[2] < 2.1
    assert 2.0 < errs[2] * 400 < 2.5     # the constant quoted in docs/theory.md §6 (about 2.3)


def test_df_limits_of_the_closed_form():
    """Sanity of the reference itself: D -> k_h at low and -> 1.619 omega_h/w at -38.15 deg at high frequency."""
    lo = closed_form_df(K_H, OMEGA_H, 1e-3)
    hi = closed_form_df(K_H, OMEGA_H, 1e7)
    assert abs(lo - K_H) < 1e-4
    assert abs(abs(hi) * 1e7 / OMEGA_H - np.hypot(1, 4 / np.pi)) < 1e-3
    assert abs(np.degrees(np.angle(hi)) + 38.146) < 0.01
