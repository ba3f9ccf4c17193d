"""Single-precision build: arithmetic checked against numpy float32, deviation from double pinned."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from cbuild import drive, harness, shared_library, write

from higs_cli.codegen import controller_spec, generate, loop_spec
from higs_cli.codegen.reference import float_deviation, run_controller
from higs_cli.plant import Implementation
from higs_cli.sim.engine import simulate
from higs_cli.sim.scenarios import Scenario

# The stated bound (docs/codegen.md): single precision moves the MEMS pulse response by at most
# 1e-6 of max |y|; measured 7.9e-8 (float32 rounds at 6e-8 relative, the loop does not amplify it).
FLOAT_BOUND = 1e-6


def _spec(mems, real, **imp):
    plant, ctrl = mems
    merged = plant.implementation.merged(ctrl.implementation).merged(Implementation(**imp))
    return plant, controller_spec(ctrl, merged, prefix=f"m_{real}", real=real, source="test")


def test_float_controller_matches_float32_arithmetic(mems, tmp_path):
    plant, spec = _spec(mems, "float", delay_samples=1, output_limit=(0.05,))
    e = simulate(plant, mems[1], Scenario(), implementation=Implementation(delay_samples=1)).closed_loop.y
    lib = shared_library(write(generate(spec), tmp_path), spec.prefix)
    u_c, _ = drive(lib, spec, e)
    u_ref = run_controller(spec, e)
    assert u_c.dtype == np.float32 and u_ref.dtype == np.float32
    np.testing.assert_array_equal(u_c.view(np.uint32), u_ref.view(np.uint32))
    assert np.max(np.abs(u_c)) == np.float32(0.05)


def test_float_build_within_bound_of_double(mems, tmp_path):
    plant, spec = _spec(mems, "float")
    loop = loop_spec(plant, spec, Scenario())
    yf = harness(write(generate(spec, loop), tmp_path / "f"), spec.prefix)[:, 1:3]
    dspec = replace(spec, real="double", prefix="m_double")
    yd = harness(write(generate(dspec, loop), tmp_path / "d"), dspec.prefix)[:, 1:3]
    rel = np.max(np.abs(yf - yd)) / np.max(np.abs(yd))
    assert 0 < rel <= FLOAT_BOUND
    # the number `higs codegen --real float` reports (a Python model of the same arithmetic)
    rep = float_deviation(spec, loop)
    assert rep["complete"] and rep["relative"] <= FLOAT_BOUND
    assert 0.2 * rel <= rep["relative"] <= 5 * rel
