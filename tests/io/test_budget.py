"""Issue 10, group 4: budgets are projected from measured bytes per sample, refused before running."""

from __future__ import annotations

import numpy as np
import pytest

from higs_cli.errors import ArgumentError
from higs_cli.io import budget


def test_measured_bytes_per_sample_match_what_the_run_allocates():
    def run(n):  # allocates exactly 8 bytes per sample (one float64 array), plus nothing else
        a = np.ones(n)
        return float(a.sum())

    per, _sec, _base = budget.measure(run, (20_000, 60_000))
    assert 7.5 <= per <= 8.5  # independent: numpy's float64 is 8 bytes


def test_request_past_the_bound_is_refused_before_the_full_run():
    calls = []

    def run(n):
        calls.append(n)
        np.ones(n)

    with pytest.raises(ArgumentError, match="GiB") as info:
        budget.check_run_budget(run, 1e12, argument="scenario.duration_s", what="a test run")
    assert "\n" not in str(info.value)
    assert max(calls) <= budget.PROBE_SAMPLES[1]  # only short probes ran, never the 1e12 request
    assert budget.check_run_budget(run, 1e3, argument="d", what="small") is None  # no probe needed


def test_sampled_df_cost_is_bounded_before_running():
    from higs_cli.freq.element import sampled_df

    with pytest.raises(ArgumentError, match="kernel steps"):
        sampled_df(1.0, 100.0, [2 * np.pi * 10.0], 1e12)
