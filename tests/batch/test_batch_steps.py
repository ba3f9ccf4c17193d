"""The real steps (certify, design, simulate) as the batch runs them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from batch_helpers import PLANTS  # noqa: E402  (on sys.path via conftest)

from higs_cli.batch.core import file_hash
from higs_cli.batch.worker import Task, run_plant


def _run(path: Path, steps: tuple[str, ...]) -> dict:
    return run_plant(Task(0, str(path), str(path.resolve()), file_hash(path), steps))


@pytest.mark.parametrize("stem", ["chain3_mimo_2x2", "beam_pinned_5modes", "sign_flipped"])
def test_certify_numbers_match_an_independent_dc_gain(stem):
    """G(0) numbers in the record equal -C A^-1 B from a plain solve; k_h bound = 1/lambda_max."""
    from higs_cli.io.files import load_plant

    path = PLANTS / f"{stem}.yaml"
    ss = load_plant(path).ss
    g0 = ss.D - ss.C @ np.linalg.solve(ss.A, ss.B)
    ev = np.linalg.eigvalsh(0.5 * (g0 + g0.T))
    rec = _run(path, ("certify",))
    nums = rec["numbers"]
    assert rec["status"] == "pass" and rec["verdict"] == rec["expected_verdict"]
    assert nums["certify.dc_gain_sym_eig_min"] == pytest.approx(ev[0], rel=1e-9)
    assert nums["certify.dc_gain_sym_eig_max"] == pytest.approx(ev[-1], rel=1e-9)
    if ev[-1] > 0:
        assert nums["certify.k_h_equal_max"] == pytest.approx(1 / ev[-1], rel=1e-9)
    else:
        assert nums["certify.k_h_equal_max"] is None
    if rec["verdict"] == "not_ni":
        assert nums["certify.violation_bands"] >= 1 and nums["certify.worst_violation"] < 0


def test_design_skipped_for_not_ni_and_simulate_follows():
    rec = _run(PLANTS / "sign_flipped.yaml", ("certify", "design", "simulate"))
    assert rec["status"] == "pass"
    assert rec["steps"]["design"]["status"] == "skipped"
    assert rec["steps"]["simulate"]["status"] == "skipped"
    assert "design was skipped" in rec["steps"]["simulate"]["message"]


@pytest.mark.slow
def test_mems_design_then_simulate_confirms_the_sweep():
    """The simulate step (discrete engine) reproduces the design sweep's chosen settling times and
    overshoot (numba batch kernel): two implementations agree; K_h satisfies the paper's LMI."""
    rec = _run(PLANTS / "mems_2dof.yaml", ("certify", "design", "simulate"))
    assert rec["status"] == "pass", rec["error"]
    d, s = rec["steps"]["design"]["numbers"], rec["steps"]["simulate"]["numbers"]
    # docs/theory.md §8: equal gains must stay below 1/lambda_max(sym G0) = 0.96996
    assert max(d["k_h"]) < 0.96996
    assert d["lmi_margin"] > 0
    assert s["diverged"] is False and s["sample_rate_hz"] == 80000.0
    assert s["settling_time_closed_s"] == pytest.approx(d["settling_time_s"], rel=1e-9)
    assert s["overshoot_closed_pct"] == pytest.approx(d["overshoot_pct"], rel=1e-6)
    # the HIGS loop settles faster than the open loop (the paper's experiment)
    assert all(c < o for c, o in zip(s["settling_time_closed_s"], s["settling_time_open_s"]))
    assert s["sector_max_violation"] <= 1e-12
