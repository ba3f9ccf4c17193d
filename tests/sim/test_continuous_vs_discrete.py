"""The sampled (discrete) engine converges to the continuous one at first order; MEMS pulse run.

The discrete engine (integrate-then-project, ZOH plant) is an independent algorithm: it has no
guards, no event location and no mode logic, so agreement checks the continuous engine's
event handling, and the slope checks the discrete engine's order (docs/theory.md §6).
"""

from __future__ import annotations

import numpy as np
import pytest

from higs_cli.controller import Controller
from higs_cli.lti import dc_gain
from higs_cli.plant import Implementation, StateSpace
from higs_cli.sim import discrete  # noqa: E402
from higs_cli.sim.continuous import simulate_continuous
from higs_cli.sim.scenarios import Scenario


def _imp(fs):
    return Implementation(sample_rate_hz=fs, delay_samples=0, output_limit=None)


def _errors(ss, ctrl, sc, f_out, rates):
    tr = simulate_continuous(ss, ctrl, sc, output_dt=1 / f_out)
    errs = []
    for fs in rates:
        td = discrete.simulate_discrete(ss, ctrl, sc, _imp(fs))
        step = int(round(fs / f_out))
        yd = td.y[::step][:tr.t.size]
        assert yd.shape == tr.y.shape
        errs.append(np.max(np.abs(yd - tr.y)) / np.max(np.abs(tr.y)))
    slope = np.polyfit(np.log(1 / np.asarray(rates)), np.log(errs), 1)[0]
    return tr, np.array(errs), slope


W0 = 2 * np.pi * 10
SISO = StateSpace(np.array([[0.0, 1.0], [-W0 * W0, -2 * 0.02 * W0]]), np.array([[0.0], [1.0]]),
                  np.array([[1.0, 0.0]]), np.zeros((1, 1)))
K0 = 0.6 * W0 * W0


@pytest.mark.parametrize("ctrl", [Controller("higs", (K0,), (K0 * W0 / 2,)),
                                  Controller("cascade_higs", (np.sqrt(K0),) * 2, (np.sqrt(K0) * W0 / 2,) * 2)],
                         ids=["higs", "cascade"])
def test_first_order_convergence_siso_pulse(ctrl):
    sc = Scenario(kind="pulse", duration_s=0.3, frequency_hz=5.0, amplitude=1.0)
    tr, errs, slope = _errors(SISO, ctrl, sc, 1000.0, [2000, 4000, 8000, 16000])
    assert tr.events >= 3
    assert 0.8 <= slope <= 1.3, (errs, slope)
    assert errs[-1] < 5e-3


def test_first_order_convergence_mems_multi_higs(mems_plant, paper_controller):
    """The paper's loop: at 1.28..10.24 MHz the sampled loop is in its first-order regime."""
    sc = Scenario(kind="pulse", duration_s=0.06)
    _, errs, slope = _errors(mems_plant.ss, paper_controller, sc, 80000.0, [1.28e6, 2.56e6, 5.12e6, 10.24e6])
    assert 0.8 <= slope <= 1.3, (errs, slope)
    assert errs[-1] < 0.01


def _settle_after(t, y, t0, t1, band):
    m = (t >= t0) & (t < t1)
    out = np.nonzero(np.abs(y[m]) > band)[0]
    return (t[m][out[-1]] - t0) if out.size else 0.0


def test_mems_pulse_continuous_vs_80khz(mems_plant, paper_controller):
    """0.06 s of the paper's pulse train: the exact loop settles, and the 80 kHz loop agrees loosely.

    Tolerance: docs/theory.md §6 says sampling changes the damping of this loop a lot; the test
    above measures the gap shrinking at first order (about 3 % of the peak at 1.28 MHz), so at
    80 kHz (16x coarser, pre-asymptotic) a gap of up to 30 % of the peak in the transient is the
    expected sampling effect, while the DC levels (no sampling effect at DC) must agree tightly.
    """
    ss, ctrl = mems_plant.ss, paper_controller
    sc = Scenario(kind="pulse", duration_s=0.06)
    tr = simulate_continuous(ss, ctrl, sc, output_dt=1 / 80000)
    td = discrete.simulate_discrete(ss, ctrl, sc, _imp(80000.0))
    assert not tr.diverged and tr.t.size == td.t.size
    np.testing.assert_allclose(tr.t, td.t, atol=1e-15)
    peak = np.max(np.abs(tr.y))
    gap = np.max(np.abs(tr.y - td.y)) / peak
    assert gap <= 0.3
    # DC level while the pulse is high: (I - G0 K)^-1 G0 w (positive feedback)
    G0 = dc_gain(ss)
    level = np.linalg.solve(np.eye(2) - G0 @ np.diag(ctrl.k_h), G0 @ np.array([0.1, 0.1]))
    i = np.searchsorted(tr.t, 0.0499)
    np.testing.assert_allclose(tr.y[i], level, rtol=1e-5)
    np.testing.assert_allclose(td.y[i], level, rtol=1e-5)
    # settled at the end, and after the falling edge at least twice as fast as the open loop
    assert np.max(np.abs(tr.y[-1])) <= 1e-6 * peak
    ol = simulate_continuous(ss, None, sc, output_dt=1 / 80000)
    for j in range(2):
        band = 0.02 * abs(level[j])
        t_cl = _settle_after(tr.t, tr.y[:, j], 0.05, 0.06, band)
        t_ol = _settle_after(ol.t, ol.y[:, j], 0.05, 0.06, band)
        assert t_cl < 0.5 * t_ol
