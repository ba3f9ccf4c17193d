"""Work of a design: the coarse grid split into chunks, the robustness runs in one batch call with
the numbers of separate calls, and the hook before the first sweep run."""

from __future__ import annotations

import itertools
import math
from types import SimpleNamespace

import numpy as np
import pytest

from higs_cli.synthesis import sweep as sw
from tests.design.test_sweep import fake_batch  # scoring function in place of the batch kernel


def bowl(k, w):
    u, v = math.log(w[0] / 7000.0), math.log(w[1] / 9000.0)
    return 1e-3 * (1 + (u - 0.6 * v) ** 2 + v ** 2 + 4 * (k[0] - 0.8) ** 2)


def test_the_coarse_grid_of_a_design_is_split_into_chunks():
    calls: list = []
    sw.run_sweep(ctrl_type="multi_higs", gains_for=lambda f: np.array([f, f]),
                 grid=[np.geomspace(1000, 40000, 13)] * 2, fractions=(0.4, 0.6, 0.8, 1.0), metric="settling",
                 weights=(1, 1, 1), max_overshoot=None, refine_rounds=3, simulate_batch=fake_batch(bowl, calls=calls),
                 open_loop={"settling_time_s": [1.0, 1.0], "overshoot_pct": [100.0, 100.0], "iae": [1.0, 1.0]})
    sizes = [len(K) for K, _ in calls]
    assert sum(sizes) > 4 * sw.CHUNK and max(sizes) <= sw.CHUNK   # the coarse grid was split


@pytest.mark.parametrize("ctype,c", [("multi_higs", 2), ("multi_higs", 3), ("cascade_higs", 2)])
def test_robustness_in_one_call_equals_separate_calls(ctype, c):
    # second method: the perturbations evaluated group by group, straight from the scoring function
    def fn(k, w):
        return 1e-3 * (1 + sum(math.log(wi / (5000.0 + 1000 * i)) ** 2 for i, wi in enumerate(w))
                       + (k[0] - 0.7) ** 2) if w[0] < 5600 else math.inf   # some perturbed runs rejected

    k = np.array([0.7, 0.5, 0.6][:c])
    w = np.array([5400.0, 6100.0, 7050.0][:c])
    calls: list = []
    runner = sw._Runner(ctype, lambda f: k, fake_batch(fn, p=2, calls=calls), None)
    runner.run([(1.0, w)], 0, "one point")
    ol = {"settling": 1.0, "overshoot": 100.0, "iae": 1.0}
    rob = sw._robustness(runner, 0, "settling", (1, 1, 1), ol, None)
    assert len(calls) == 2                            # the point itself, then all perturbations at once
    for key, par, r in [(f"{r:g}", "omega_h", r) for r in sw.ROBUST_RADII] + [("k_h 0.1", "k_h", sw.ROBUST_K_RADIUS)]:
        if c <= 2:
            dirs = [np.array(d) for d in itertools.product((-1.0, 0.0, 1.0), repeat=c) if any(d)]
        elif par == "omega_h":
            dirs = [s * np.eye(c)[i] for i in range(c) for s in (-1.0, 1.0)]
        else:
            dirs = [s * np.ones(c) for s in (-1.0, 1.0)]
        pts = [(k, w * (1 + r * d)) if par == "omega_h" else (k * (1 + r * d), w) for d in dirs]
        pts = [(kk, ww) for kk, ww in pts if sw._admissible(ctype, kk, ww)]
        scores = [fn(kk, ww) for kk, ww in pts]
        finite = [s for s in scores if math.isfinite(s)]
        want = {"runs": len(pts), "worst_score": max(finite) if finite else None,
                "rejected": sum(1 for s in scores if not math.isfinite(s)), "parameter": par, "radius": r}
        if not pts:
            assert key not in rob
            continue
        got = rob[key]
        assert got["runs"] == want["runs"] and got["rejected"] == want["rejected"]
        assert got["parameter"] == par and got["radius"] == r
        assert (got["worst_score"] is None) == (want["worst_score"] is None)
        if want["worst_score"] is not None:
            assert got["worst_score"] == want["worst_score"]      # same arithmetic: bit for bit


def test_before_sweep_hook_runs_once_before_the_first_sweep_run(mems_plant):
    from higs_cli.synthesis import DesignOptions
    from higs_cli.synthesis import design_controller as design

    events: list[str] = []

    def sim(K, W):
        events.append("run")
        st = np.full((len(K), 2), 1e-3)
        return SimpleNamespace(settling_time_s=st, overshoot_pct=st, iae=st, diverged=np.zeros(len(K), bool),
                               settled=np.ones((len(K), 2), bool))

    design(mems_plant, DesignOptions(grid_points=3, refine_rounds=1), simulate_batch=sim,
           before_sweep=lambda: events.append("hook"))
    assert events[0] == "hook" and events.count("hook") == 1 and events.count("run") >= 2
