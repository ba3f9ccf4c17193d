"""Computation delay and actuator saturation against cases computed by hand.

Plant dx/dt = -x + u, y = x, sampled at T = ln 2: exactly Ad = 1/2, Bd = 1/2. HIGS k_h = 1,
T omega_h = 1/2, step w = 1. Integrate-then-project by hand (x_h between 0 and k_h e_{k+1}):

no delay   u = 1, 1, 1.25, 1.625, 2.125 ; x_h5 = clip(1.125 + 0.5*1.3125, 0..1.71875) = 1.71875 (projected)
delay 1    u_k = 1 + x_h[k-1]: u = 1, 1, 1, 1.25, 1.625
limit 0.3  u_k = 1 + clip(x_h[k], +-0.3): u = 1, 1, 1.25, 1.3, 1.3
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from higs_cli.controller import Controller
from higs_cli.plant import Implementation, StateSpace
from higs_cli.sim.discrete import simulate_discrete
from higs_cli.sim.scenarios import Scenario

SS = StateSpace(np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[0.0]]))
T = math.log(2.0)
CTRL = Controller("higs", k_h=(1.0,), omega_h=(0.5 / T,))


def run(delay=0, limit=None, steps=6):
    imp = Implementation(sample_rate_hz=1 / T, delay_samples=delay, output_limit=limit)
    sc = Scenario(kind="step", amplitude=1.0, duration_s=(steps - 1) * T)
    return simulate_discrete(SS, CTRL, sc, imp)


def test_no_delay_by_hand():
    tr = run()
    np.testing.assert_allclose(tr.u[:5, 0], [1, 1, 1.25, 1.625, 2.125], rtol=1e-12)
    np.testing.assert_allclose(tr.y[:6, 0], [0, 0.5, 0.75, 1.0, 1.3125, 1.71875], rtol=1e-12)
    np.testing.assert_allclose(tr.x_h[5, 0], 1.71875, rtol=1e-12)
    assert list(tr.mode[:6, 0]) == [0, 0, 0, 0, 0, 1]     # the projection is hit at sample 5


def test_one_sample_delay_by_hand():
    tr = run(delay=1)
    np.testing.assert_allclose(tr.u[:5, 0], [1, 1, 1, 1.25, 1.625], rtol=1e-12)
    np.testing.assert_allclose(tr.y[:5, 0], [0, 0.5, 0.75, 0.875, 1.0625], rtol=1e-12)


def test_two_sample_delay_shifts_the_controller_output():
    base, d2 = run(steps=12), run(delay=2, steps=12)
    # the HIGS state sequence differs (the loop changed), but u - w is the delayed x_h of that run
    np.testing.assert_array_equal(d2.u[:2, 0], [1.0, 1.0])
    np.testing.assert_allclose(d2.u[2:, 0] - 1.0, d2.x_h[:-2, 0], rtol=1e-15)
    assert not np.allclose(base.y, d2.y)


def test_saturation_by_hand():
    tr = run(limit=(0.3,))
    np.testing.assert_allclose(tr.u[:5, 0], [1, 1, 1.25, 1.3, 1.3], rtol=1e-12)
    # the HIGS state itself is not clipped (the sector bounds it): x_h3 = 0.625
    np.testing.assert_allclose(tr.x_h[3, 0], 0.625, rtol=1e-12)


@pytest.mark.parametrize("limit", [(0.05, 0.02), (0.01,)])
def test_saturation_bounds_the_controller_output(mems_plant, paper_controller, limit):
    imp = Implementation(sample_rate_hz=80000, output_limit=limit)
    tr = simulate_discrete(mems_plant.ss, paper_controller, Scenario(duration_s=0.06), imp)
    lim = np.broadcast_to(np.asarray(limit), (2,))
    uc = tr.u - tr.w
    assert np.all(np.abs(uc) <= lim * (1 + 1e-15))
    assert np.all(np.abs(uc).max(axis=0) >= lim * (1 - 1e-12))   # the limit is reached
