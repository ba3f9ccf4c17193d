"""The sweep's chunk width rule: as wide as the padding allows, but never leaving a thread idle."""

import pytest

from higs_cli.sim.batch import LANE_WIDTHS, lanes_for


@pytest.mark.parametrize("runs", [1, 7, 8, 9, 63, 100, 169, 256, 257, 827, 4096])
@pytest.mark.parametrize("threads", [1, 2, 8])
def test_width_pads_at_most_a_quarter_and_feeds_every_thread(runs, threads):
    L = lanes_for(runs, threads)
    chunks = -(-runs // L)
    if any(-(-runs // W) * W - runs <= runs // 4 for W in LANE_WIDTHS):
        assert chunks * L - runs <= runs // 4
    else:  # nothing pads little enough (a few runs): the narrowest width
        assert L == LANE_WIDTHS[-1]
    # no wider width satisfies both rules (the chosen one is the widest)
    for W in LANE_WIDTHS:
        if W > L and -(-runs // W) * W - runs <= runs // 4:
            assert -(-runs // W) < threads
    if any(-(-runs // W) >= threads and -(-runs // W) * W - runs <= runs // 4 for W in LANE_WIDTHS):
        assert chunks >= threads


def test_the_bench_sweep_splits_over_two_threads():
    assert lanes_for(256, 2) == 128 and lanes_for(256, 1) == 256
