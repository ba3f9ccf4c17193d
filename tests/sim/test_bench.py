"""`higs bench`: the fields are present and physically sane (no speed thresholds: not a timed test)."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from higs_cli.cli.app import app


def test_bench_fields(tmp_path):
    out = tmp_path / "bench.json"
    res = CliRunner().invoke(app, ["bench", "--repeats", "1", "--json", str(out)])
    assert res.exit_code == 0, res.output
    d = json.loads(out.read_text())
    for key in ("single_steps_per_s", "batch_sim_steps_per_s", "batch_peak_rss_mb", "python_control_steps_per_s"):
        assert key in d and key in res.output
    assert d["batch_runs"] == 256 and d["batch_steps_per_run"] == 80001
    assert np.isfinite(d["single_steps_per_s"]) and d["single_steps_per_s"] > 0
    assert np.isfinite(d["batch_sim_steps_per_s"]) and d["batch_sim_steps_per_s"] > 0
    # a python process with numpy + numba cannot use less than ~20 MB, and the sweep stores no trajectories
    assert d["batch_peak_rss_mb"] is None or 20 < d["batch_peak_rss_mb"] < 2000
    if d["python_control_steps_per_s"] is not None:
        assert d["speedup_vs_python_control"] == d["single_steps_per_s"] / d["python_control_steps_per_s"]
    # the in-run yardstick and the flop count: MEMS has n = 4 states, m = p = c = 2 channels
    assert d["reference_generic_steps_per_s"] > 0
    assert d["batch_vs_reference"] == d["batch_sim_steps_per_s"] / d["reference_generic_steps_per_s"]
    assert d["flops_per_step"] == 2 * 4 * (4 + 2) + 4 + 2 * 2 * 4 + 3 * 2
    assert d["fma_peak_flops_per_s_per_thread"] > 0 and d["batch_fraction_of_fma_peak"] > 0
    # a 1 s run and a 256-run sweep are below the accelerator's work threshold: the generic kernels
    assert d["sweep_kernel"] == d["single_kernel"] == "generic n4 m2 p2 ctype1 delay0"
    acc = d["single_accelerated_steps_per_s"]
    assert acc > 0 and d["single_accelerated_vs_reference"] == acc / d["reference_generic_steps_per_s"]
    assert "single_accelerated_vs_reference" in res.output


def test_yardstick_is_the_refsim_loop():
    """The yardstick's y against the same loop written with numpy (y_k = C x_k stored; x+ = Ad x +
    Bd (xh + d_k); xh+ = clip(xh + T omega_h y_k, between 0 and k_h y_k))."""
    from higs_cli.sim.yardstick import reference_loop

    rng = np.random.default_rng(3)
    n, m, N = 4, 2, 300
    Ad = np.diag(rng.uniform(0.9, 0.99, n)) + 0.01 * rng.standard_normal((n, n))
    Bd, C = rng.standard_normal((n, m)), rng.standard_normal((m, n))
    k, tom = np.array([0.5, 0.6]), np.array([0.1, 0.2])
    d = 0.1 * (np.arange(N)[:, None] % 40 < 20) * np.ones((1, m))
    Y = np.empty((N, m))
    reference_loop(Ad, Bd, C, k, tom, d, np.zeros(n), np.zeros(m), Y)
    x, xh, ref = np.zeros(n), np.zeros(m), []
    for j in range(N):
        y = C @ x
        ref.append(y)
        x = Ad @ x + Bd @ (xh + d[j])
        xh = np.clip(xh + tom * y, np.minimum(k * y, 0), np.maximum(k * y, 0))
    np.testing.assert_allclose(Y, np.array(ref), rtol=1e-12, atol=1e-15)
    assert np.abs(Y).max() > 1e-3


def test_bench_plant_needs_controller():
    res = CliRunner().invoke(app, ["bench", "--plant", "chain3_mimo_2x2"])
    assert res.exit_code == 2
    text = getattr(res, "stderr", "") or res.output
    assert "--controller" in text


def test_bench_bad_option():
    res = CliRunner().invoke(app, ["bench", "--repeats", "zero"])
    assert res.exit_code == 2
    text = getattr(res, "stderr", "") or res.output
    assert len([ln for ln in text.splitlines() if ln.strip()]) == 1 and "--repeats" in text
