"""The compiled double controller, driven by the e-sequence of a discrete-engine run, returns the
engine's controller output and state bit for bit (uint64 views)."""

from __future__ import annotations

import numpy as np
import pytest
from cbuild import bits, drive, shared_library, write

from higs_cli.codegen import controller_spec, generate
from higs_cli.plant import Implementation
from higs_cli.sim.engine import simulate
from higs_cli.sim.scenarios import Scenario


def _case(plant, ctrl, override, scenario, tmp_path, prefix):
    res = simulate(plant, ctrl, scenario, implementation=override)
    cl = res.closed_loop
    imp = plant.implementation.merged(ctrl.implementation).merged(override)
    spec = controller_spec(ctrl, imp, prefix=prefix, source="test")
    lib = shared_library(write(generate(spec), tmp_path), prefix)
    nch = spec.n_channels
    u_c, xh_c = drive(lib, spec, cl.y[:, :nch])
    return cl, spec, u_c, xh_c


def _assert_identical(cl, u_c, xh_c):
    np.testing.assert_array_equal(bits(xh_c), bits(cl.x_h))        # HIGS states
    np.testing.assert_array_equal(bits(cl.w + u_c), bits(cl.u))     # plant input u = w + controller output


@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("limit", [None, (0.05,)])
def test_mems_paper_controller(mems, tmp_path, delay, limit):
    plant, ctrl = mems
    override = Implementation(delay_samples=delay, output_limit=limit)
    cl, spec, u_c, xh_c = _case(plant, ctrl, override, Scenario(), tmp_path, "mems")
    _assert_identical(cl, u_c, xh_c)
    # the run exercises both modes on both channels, and the limit binds when set
    assert np.all((cl.mode == 1).any(axis=0)) and np.all((cl.mode == 0).any(axis=0))
    assert np.count_nonzero(cl.x_h) > 0.9 * cl.x_h.size
    if limit is not None:
        assert np.max(np.abs(cl.x_h)) > 2 * limit[0]
        assert np.max(np.abs(u_c)) == limit[0]
    # y_0 = 0 makes x_h[0] = x_h[1] = 0, x_h[2] != 0: the first nonzero output is delay samples later
    assert np.flatnonzero(np.any(u_c != 0, axis=1))[0] == delay + 2


def test_cascade_on_siso_library_plant(chain2, tmp_path):
    plant, ctrl = chain2
    cl, spec, u_c, xh_c = _case(plant, ctrl, None, Scenario(duration_s=2.0), tmp_path, "casc")
    assert spec.n_states == 2 and spec.n_channels == 1
    _assert_identical(cl, u_c, xh_c)
    assert np.all((cl.mode == 1).any(axis=0)) and np.all((cl.mode == 0).any(axis=0))


def test_cascade_with_delay_and_limit(chain2, tmp_path):
    plant, ctrl = chain2
    override = Implementation(delay_samples=2, output_limit=(0.002,))
    cl, spec, u_c, xh_c = _case(plant, ctrl, override, Scenario(duration_s=2.0), tmp_path, "casc2")
    _assert_identical(cl, u_c, xh_c)
    assert np.max(np.abs(cl.x_h[:, 1])) > 1.5 * 0.002 and np.max(np.abs(u_c)) == 0.002
