"""K_h LMI against closed forms (docs/theory.md §4 and §8)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from higs_cli.errors import NegativeResult
from higs_cli.lti import dc_gain
from higs_cli.synthesis.lmi import gain_report, solve_gains


def lam_max_sym(G0):
    return float(np.linalg.eigvalsh(0.5 * (G0 + G0.T))[-1])


def test_mems_equal_gain_bound_matches_published_number(mems_plant):
    G0 = dc_gain(mems_plant.ss)
    r = solve_gains(G0, ctrl_type="multi_higs", objective="max-min", max_dc_gain_increase=math.inf)
    # docs/theory.md §8: largest equal gain 1/lambda_max(sym G0) = 0.96996
    assert r.k_h[0] == pytest.approx(r.k_h[1], rel=1e-12)
    assert r.k_h[0] == pytest.approx(0.96996, abs=5e-6)
    assert r.k_h[0] == pytest.approx(1.0 / lam_max_sym(G0), rel=1e-6)
    assert r.equal_gain_bound == pytest.approx(1.0 / lam_max_sym(G0), rel=1e-12)
    assert r.margin > 0   # strictly inside after the back-off
    assert any("skew" in w for w in r.warnings)
    assert r.skew_relative == pytest.approx(np.linalg.norm(0.5 * (G0 - G0.T), 2) / np.linalg.norm(G0, 2))


def test_mems_default_dc_bound(mems_plant):
    G0 = dc_gain(mems_plant.ss)
    r = solve_gains(G0, ctrl_type="multi_higs")   # default X = 3
    assert r.k_h[0] == pytest.approx((1 - 1 / 3) / lam_max_sym(G0), rel=1e-6)
    assert r.dc_gain_increase <= 3.0
    assert r.dc_gain_increase == pytest.approx(3.0, rel=1e-5)
    assert r.margin > 0


def test_paper_gains_check_matches_theory(mems_plant):
    # docs/theory.md §8: eig(K^-1 - sym G0) = 0.749, 0.773 and about 2.4x DC-gain increase
    margin, inc = gain_report(dc_gain(mems_plant.ss), [0.5617, 0.6003])
    assert margin == pytest.approx(0.749, abs=5e-4)
    assert inc == pytest.approx(2.4, abs=0.05)


@pytest.mark.parametrize("objective", ["max-trace", "logdet"])
@pytest.mark.parametrize("X", [math.inf, 3.0, 1.5])
def test_decoupled_plant_per_channel_bounds(objective, X):
    g = np.array([1e-4, 2.0, 0.37])
    r = solve_gains(np.diag(g), ctrl_type="multi_higs", objective=objective, max_dc_gain_increase=X)
    factor = 1.0 if math.isinf(X) else 1 - 1 / X
    np.testing.assert_allclose(r.k_h, factor / g, rtol=2e-6)


def test_decoupled_max_min_is_the_weakest_channel():
    g = np.array([0.5, 2.0])
    r = solve_gains(np.diag(g), ctrl_type="multi_higs", objective="max-min", max_dc_gain_increase=4.0)
    np.testing.assert_allclose(r.k_h, [0.75 / 2.0, 0.75 / 2.0], rtol=2e-6)


def test_margin_on_decoupled_plant():
    g = np.array([0.5, 2.0])
    eps = 0.3
    r = solve_gains(np.diag(g), ctrl_type="multi_higs", objective="max-trace", margin=eps,
                    max_dc_gain_increase=math.inf)
    np.testing.assert_allclose(r.k_h, 1 / (g + eps), rtol=2e-6)
    assert r.margin == pytest.approx(eps, rel=1e-5) and r.margin >= eps * (1 - 1e-6)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), X=st.floats(1.2, 20.0))
def test_random_psd_equal_gain_bound(seed, X):
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(3, 3))
    G0 = M @ M.T * 10 ** rng.uniform(-3, 3)
    r = solve_gains(G0, ctrl_type="multi_higs", objective="max-min", max_dc_gain_increase=X)
    assert r.k_h[0] == pytest.approx((1 - 1 / X) / lam_max_sym(G0), rel=1e-6)
    assert r.dc_gain_increase <= X
    # logdet optimum: no diagonal scaling up of any single gain stays feasible (boundary in every k_i)
    r2 = solve_gains(G0, ctrl_type="multi_higs", objective="logdet", max_dc_gain_increase=X)
    assert sum(np.log(r2.k_h)) >= sum(np.log(r.k_h)) - 1e-6
    for i in range(3):
        k = np.array(r2.loop_gain)
        k[i] *= 1.001
        _, inc = gain_report(G0, k)
        assert inc > X


def test_single_higs_and_cascade_closed_forms():
    g0 = 0.8
    r = solve_gains([[g0]], ctrl_type="higs", max_dc_gain_increase=3.0)
    assert r.k_h[0] == pytest.approx((2 / 3) / g0, rel=1e-6)
    # SISO static closed loop in gain mode: y = g0 / (1 - k g0) w: the increase is exactly X
    assert r.static_gain_closed_loop[0, 0] / g0 == pytest.approx(3.0, rel=1e-5)
    c = solve_gains([[g0]], ctrl_type="cascade_higs", max_dc_gain_increase=math.inf)
    k1, k2 = c.k_h
    assert k1 * k2 == pytest.approx(1 / g0, rel=1e-6) and k1 * k2 * g0 < 1
    assert k1 == pytest.approx(k2)


def test_gain_fraction_scales_the_optimum(mems_plant):
    G0 = dc_gain(mems_plant.ss)
    full = solve_gains(G0, ctrl_type="multi_higs", objective="logdet")
    half = solve_gains(G0, ctrl_type="multi_higs", objective="logdet", gain_fraction=0.5)
    np.testing.assert_allclose(half.k_h, 0.5 * np.array(full.optimum_loop_gain), rtol=1e-12)
    lam = float(np.max(np.linalg.eigvals(G0 @ np.diag(half.k_h)).real))
    assert half.dc_gain_increase == pytest.approx(1 / (1 - lam), rel=1e-3)   # G0 nearly symmetric


def test_not_psd_is_refused():
    with pytest.raises(NegativeResult, match="not positive semidefinite"):
        solve_gains(np.diag([1.0, -0.1]), ctrl_type="multi_higs")


def test_min_gain_makes_margin_infeasible_with_closed_form_explanation():
    G0 = np.array([[1.0, 0.2], [0.2, 0.5]])
    kmin = 0.5
    best = 1 / kmin - lam_max_sym(G0)   # largest margin with K >= kmin I
    with pytest.raises(NegativeResult, match="infeasible") as exc:
        solve_gains(G0, ctrl_type="multi_higs", margin=best * 1.01, min_gain=kmin, max_dc_gain_increase=math.inf)
    assert f"{best:.6g}" in str(exc.value)
    r = solve_gains(G0, ctrl_type="multi_higs", margin=best * 0.99, min_gain=kmin, max_dc_gain_increase=math.inf)
    assert min(r.k_h) >= kmin * (1 - 1e-6) and r.margin >= best * 0.99 * (1 - 1e-6)


def test_zero_dc_channel_needs_a_margin():
    with pytest.raises(NegativeResult, match="zero DC gain"):
        solve_gains(np.diag([1.0, 0.0]), ctrl_type="multi_higs")
    r = solve_gains(np.diag([1.0, 0.0]), ctrl_type="multi_higs", objective="max-trace", margin=0.5,
                    max_dc_gain_increase=math.inf)
    np.testing.assert_allclose(r.k_h, [1 / 1.5, 1 / 0.5], rtol=2e-6)
