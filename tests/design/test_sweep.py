"""The omega_h sweep core: finds brute-force optima, rejects what it must, tunes MIMO jointly."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from higs_cli.synthesis.sweep import run_sweep, score_runs


def fake_batch(fn, p=1, calls=None):
    """A scoring function in place of the batch kernel: fn(k (c,), w (c,)) -> settling time."""
    def sim(K, W):
        if calls is not None:
            calls.append((K.copy(), W.copy()))
        st = np.array([fn(k, w) for k, w in zip(K, W)])
        div = ~np.isfinite(st)
        stp = np.repeat(np.where(div, np.nan, st)[:, None], p, axis=1)
        return SimpleNamespace(settling_time_s=stp, overshoot_pct=stp * 1e3, iae=stp * 1e-2,
                               diverged=div, settled=np.repeat(~div[:, None], p, axis=1))
    return sim


OPEN = {"settling_time_s": [1.0], "overshoot_pct": [100.0], "iae": [1.0]}


def test_mimo_joint_optimum_with_gain_fraction():
    # coupled bowl in log(omega): the optimum of channel 1 depends on channel 2 (joint tuning needed)
    a, b, f_star = 7000.0, 9000.0, 0.8

    def fn(k, w):
        u, v = math.log(w[0] / a), math.log(w[1] / b)
        return 1e-3 * (1 + (u - 0.6 * v) ** 2 + v ** 2 + 4 * (k[0] - f_star) ** 2)

    calls = []
    grid = [np.geomspace(1000, 40000, 13)] * 2
    out = run_sweep(ctrl_type="multi_higs", gains_for=lambda f: np.array([f, f]), grid=grid,
                    fractions=(0.4, 0.6, 0.8, 1.0), metric="settling", weights=(1, 1, 1), max_overshoot=None,
                    refine_rounds=3, simulate_batch=fake_batch(fn, 2, calls), open_loop=OPEN)
    ch = out.chosen_dict()
    assert abs(math.log(ch["omega_h"][0] / a)) < 0.05 and abs(math.log(ch["omega_h"][1] / b)) < 0.05
    assert ch["gain_fraction"] == pytest.approx(f_star)
    # brute force on a grid 10x finer than the coarse one
    fine = np.geomspace(1000, 40000, 130)
    brute = min(fn(np.array([f_star] * 2), np.array([x, y])) for x in fine for y in fine)
    assert ch["score"] <= brute * (1 + 1e-3)
    # every run closed both loops (joint tuning, never one channel open)
    assert all(np.all(W > 0) for _, W in calls)


def test_rejections_and_overshoot_constraint():
    def fn(k, w):
        if w[0] > 20000:
            return math.inf                      # 'diverged'
        return 1e-3 * (1 + math.log(w[0] / 15000) ** 2)   # best at 15000 ...

    sim = fake_batch(fn)

    def sim_os(K, W):   # ... but overshoot grows with omega_h: cap 1.3 % allows omega_h <= ~5000
        r = sim(K, W)
        r.overshoot_pct = (W[:, :1] / 5000.0) * 1.3
        return r

    out = run_sweep(ctrl_type="higs", gains_for=lambda f: np.array([f]), grid=[np.geomspace(1000, 40000, 17)],
                    fractions=(1.0,), metric="settling", weights=(1, 1, 1), max_overshoot=1.3, refine_rounds=4,
                    simulate_batch=sim_os, open_loop=OPEN)
    counts = out.rejected_counts()
    assert counts["diverged"] > 0 and counts["overshoot > 1.3 %"] > 0
    ch = out.chosen_dict()
    assert ch["overshoot_pct"][0] <= 1.3
    assert ch["omega_h"][0] == pytest.approx(5000, rel=0.03)   # constrained optimum: the cap edge


def test_cascade_respects_nni_condition():
    calls = []

    def fn(k, w):
        return 1e-3 * (1 + math.log(w[0] / 3000) ** 2 + math.log(w[1] / 2000) ** 2)   # unconstrained best w1 > w2

    out = run_sweep(ctrl_type="cascade_higs", gains_for=lambda f: np.array([1.0, 2.0]),
                    grid=[np.geomspace(500, 20000, 11)] * 2, fractions=(1.0,), metric="settling",
                    weights=(1, 1, 1), max_overshoot=None, refine_rounds=3,
                    simulate_batch=fake_batch(fn, 1, calls), open_loop=OPEN)
    for K, W in calls:   # k2 omega1 <= k1 omega2 for every simulated point
        assert np.all(K[:, 1] * W[:, 0] <= K[:, 0] * W[:, 1] * (1 + 1e-12))
    w1, w2 = out.chosen_dict()["omega_h"]
    # constrained optimum on the line 2 w1 = w2: minimize ln(w1/3000)^2 + ln(2 w1/2000)^2
    w1_star = math.exp((math.log(3000) + math.log(1000)) / 2)
    assert abs(math.log(w1 / w1_star)) < 0.06 and 2 * w1 <= w2 * (1 + 1e-12)


def test_mix_metric_normalizes_by_open_loop():
    agg = {"settling": np.array([0.5, 0.25]), "overshoot": np.array([10.0, 40.0]), "iae": np.array([0.5, 0.5]),
           "diverged": np.array([False, False]), "settled": np.array([True, True])}
    ol = {"settling": 1.0, "overshoot": 100.0, "iae": 1.0}
    s, _ = score_runs(agg, "mix", (1.0, 1.0, 0.0), ol, None)
    np.testing.assert_allclose(s, [0.5 + 0.1, 0.25 + 0.4])


def test_real_kernel_sweep_matches_brute_force():
    """SISO modal plant (zeta 0.3): the coarse + refined sweep reaches the brute-force minimum
    settling time over a 400-point grid of the same batch kernel (within one sample)."""
    from higs_cli.lti import dc_gain
    from higs_cli.lti.models import modal_plant
    from higs_cli.plant import Implementation
    from higs_cli.sim.batch import sweep
    from higs_cli.sim.scenarios import Scenario
    from higs_cli.synthesis.lmi import solve_gains

    ss = modal_plant([2 * np.pi * 500], [0.3], np.array([[1.0]]))
    ss = type(ss)(ss.A, ss.B * 1e7, ss.C, ss.D)
    imp = Implementation(sample_rate_hz=20000)
    sc = Scenario(kind="step", duration_s=0.0499)
    k = solve_gains(dc_gain(ss), ctrl_type="higs").k_h[0]

    def sim(K, W):
        return sweep(ss, "higs", K, W, sc, imp)

    lo, hi = 500.0, 20000.0
    out = run_sweep(ctrl_type="higs", gains_for=lambda f: np.array([k]), grid=[np.geomspace(lo, hi, 13)],
                    fractions=(1.0,), metric="settling", weights=(1, 1, 1), max_overshoot=None, refine_rounds=4,
                    simulate_batch=sim, open_loop=OPEN)
    ws = np.geomspace(lo, hi, 400)
    r = sim(np.full((ws.size, 1), k), ws[:, None])
    st = np.where(r.settled[:, 0], r.settling_time_s[:, 0], np.inf)
    assert out.n_runs < 60                       # far fewer runs than brute force
    assert out.chosen_dict()["score"] <= st.min() + 1.0 / 20000 + 1e-12
