"""The generated closed-loop harness against the discrete engine.

Bit for bit when the engine's plant update is not contracted to FMA (numba targeting a CPU without
FMA, in a subprocess); on this host's default numba build, within the stated bound (see
docs/codegen.md: the engine's plant update may use FMA, the harness must not)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cbuild import bits, harness, write
from engine_nofma import CASES, run

from higs_cli.codegen import controller_spec, generate, loop_spec
from higs_cli.sim.scenarios import Scenario

HERE = Path(__file__).parent


def _harness(case, cascade_file, tmp_path):
    from higs_cli.io.files import load_controller, load_plant

    plant_name, ctrl_name, override = CASES[case]
    plant = load_plant(plant_name)
    ctrl = load_controller(cascade_file if ctrl_name == "CASCADE" else "mems_2dof_paper")
    imp = plant.implementation.merged(ctrl.implementation).merged(override)
    spec = controller_spec(ctrl, imp, prefix="h_" + case, source="test")
    loop = loop_spec(plant, spec, Scenario())
    out = harness(write(generate(spec, loop), tmp_path), spec.prefix)
    p = loop.C.shape[0]
    return out[:, 1:1 + p], out[:, 1 + p:], loop


@pytest.fixture(scope="module")
def nofma_engine(tmp_path_factory, cascade_file):
    tmp = tmp_path_factory.mktemp("nofma")
    env = dict(os.environ, NUMBA_CPU_NAME="generic", NUMBA_CACHE_DIR=str(tmp / "numba"))
    subprocess.run([sys.executable, str(HERE / "engine_nofma.py"), str(tmp / "out.npz"), str(cascade_file)],
                   check=True, env=env, cwd=HERE, capture_output=True, text=True)
    return np.load(tmp / "out.npz")


@pytest.mark.parametrize("case", list(CASES))
def test_harness_bit_identical_to_engine_without_fma(case, nofma_engine, cascade_file, tmp_path):
    y, u, loop = _harness(case, cascade_file, tmp_path)
    assert y.shape[0] == loop.n_samples
    np.testing.assert_array_equal(bits(y), bits(nofma_engine[f"{case}_y"]))
    np.testing.assert_array_equal(bits(u), bits(nofma_engine[f"{case}_u"]))


def fma_bound(loop, y_ref, u_ref, x_scale):
    """Stated bound on |y_harness - y_engine| when the engine fuses its plant sums (docs/codegen.md).

    Per sample, a fused and an unfused sum of n + m products differ by at most
    2 (n + m) u (|Ad| |x| + |Bd| |u|) (u = 2^-53); that difference is propagated through the loop
    by at most the l1 gain from a state perturbation to y, sum_k ||C Ad^k||_inf (open loop), times
    a factor 10 for the HIGS feedback (gain mode raises the DC gain by 1/(1 - lambda(G0 K_h))).
    """
    n, m = loop.Bd.shape
    per_step = 2 * (n + m) * 2.0 ** -53 * (np.abs(loop.Ad).sum(1).max() * x_scale
                                          + np.abs(loop.Bd).sum(1).max() * np.max(np.abs(u_ref)))
    M, gain = np.eye(n), 0.0
    for _ in range(loop.n_samples):
        gain += np.abs(loop.C @ M).sum(1).max()
        M = loop.Ad @ M
    return 10 * gain * per_step


@pytest.mark.parametrize("case", list(CASES))
def test_harness_within_bound_of_default_engine(case, cascade_file, tmp_path):
    y, u, loop = _harness(case, cascade_file, tmp_path)
    y_e, u_e = run(case, cascade_file)
    # the state scale from the engine's run: x = pinv(C) y is not available, bound |x| by the
    # harness input: |x_k| <= sum_j ||Ad^j Bd|| |u| (open loop), the same l1 sum as above
    n, m = loop.Bd.shape
    M, xgain = np.eye(n), 0.0
    for _ in range(loop.n_samples):
        xgain += np.abs(M @ loop.Bd).sum(1).max()
        M = loop.Ad @ M
    bound = fma_bound(loop, y_e, u_e, xgain * np.max(np.abs(u_e)))
    dev = np.max(np.abs(y - y_e))
    assert dev <= bound
    assert bound <= 1e-6 * np.max(np.abs(y_e))     # the bound says something
