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
    assert d["sweep_kernel"].startswith("generated n4 m2 p2")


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
