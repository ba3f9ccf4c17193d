"""Metrics against closed forms: a first-order lag sampled exactly, and a decaying oscillation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from higs_cli.plant import Implementation, StateSpace
from higs_cli.sim.discrete import simulate_discrete
from higs_cli.sim.metrics import output_metrics
from higs_cli.sim.scenarios import Scenario

A_POLE = 40.0
FS = 10000.0
LAG = StateSpace(np.array([[-A_POLE]]), np.array([[2 * A_POLE]]), np.array([[1.0]]), np.zeros((1, 1)))  # G0 = 2


def test_step_metrics_of_a_first_order_lag():
    """y_k = 2 (1 - exp(-a k T)) exactly (ZOH of a constant input)."""
    sc = Scenario(kind="step", duration_s=0.5, amplitude=1.0)
    tr = simulate_discrete(LAG, None, sc, Implementation(FS))
    T = 1 / FS
    np.testing.assert_allclose(tr.y[:, 0], 2 * (1 - np.exp(-A_POLE * tr.t)), rtol=1e-12, atol=1e-14)
    m, = output_metrics(tr.t, tr.y, tr.w, sc, levels=np.array([[2.0]]))
    k_settle = math.ceil(math.log(50) / (A_POLE * T) - 1e-9)        # first k with exp(-a k T) <= 0.02
    assert m.settling_time_s == pytest.approx(k_settle * T, abs=1e-12)
    k10 = math.ceil(math.log(1 / 0.9) / (A_POLE * T))
    k90 = math.ceil(math.log(10) / (A_POLE * T))
    assert m.rise_time_s == pytest.approx((k90 - k10) * T, abs=1e-12)
    assert m.overshoot_pct == 0.0 and m.settled and m.edges == 1
    # IAE = sum 2 exp(-a k T) T (geometric series), truncated at the end of the run
    N = tr.t.size
    q = math.exp(-A_POLE * T)
    assert m.iae == pytest.approx(2 * T * (1 - q ** N) / (1 - q), rel=1e-10)
    assert m.final_value == pytest.approx(2 * (1 - math.exp(-A_POLE * 0.5)), rel=1e-12)
    assert m.peak == pytest.approx(m.final_value, rel=1e-12)


def test_pulse_metrics_worst_edge_and_default_levels():
    """Without given levels the settled level is the segment's last sample; both edges of a pulse
    are measured, and the truncated last segment is not."""
    sc = Scenario(kind="pulse", duration_s=0.45, amplitude=0.5, frequency_hz=5.0, duty=0.5)
    tr = simulate_discrete(LAG, None, sc, Implementation(FS))
    m, = output_metrics(tr.t, tr.y, tr.w, sc)
    assert m.edges == 4              # 0, 0.1, 0.2, 0.3 s; the segment from 0.4 s is shorter than 0.1 s
    T = 1 / FS
    # every edge j: y - L_j = (y_{j-1} - target)(exp(-a t) - q) with q = exp(-a 0.1 s) and step
    # (y_{j-1} - target)(q - 1), so all edges settle when exp(-a t) <= q + 0.02 (1 - q)
    q = math.exp(-A_POLE * 0.1)
    k = math.ceil(-math.log(q + 0.02 * (1 - q)) / (A_POLE * T) - 1e-9)
    assert m.settling_time_s == pytest.approx(k * T, abs=1e-12)


def test_overshoot_of_a_second_order_step():
    """Underdamped 2nd order: overshoot exp(-pi zeta / sqrt(1 - zeta^2)), sampled finely."""
    wn, z = 2 * np.pi * 20, 0.2
    ss = StateSpace(np.array([[0, 1], [-wn ** 2, -2 * z * wn]]), np.array([[0], [wn ** 2]]),
                    np.array([[1.0, 0]]), np.zeros((1, 1)))
    sc = Scenario(kind="step", duration_s=1.0)
    tr = simulate_discrete(ss, None, sc, Implementation(1e5))
    m, = output_metrics(tr.t, tr.y, tr.w, sc, levels=np.array([[0.1]]))
    assert m.overshoot_pct == pytest.approx(100 * np.exp(-np.pi * z / np.sqrt(1 - z * z)), rel=1e-4)
