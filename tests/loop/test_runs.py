"""Along simulated runs the loop certificate's W never increases beyond round-off.

Independent of the certificate's construction: the runs come from the simulation engines (the
numba sampled kernel and the exact event-driven continuous engine), W is only evaluated on them.
Random plants from the library generators, random omega_h over 0.01x..100x, both engines.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from higs_cli.controller import Controller
from higs_cli.loop import certify_loop
from higs_cli.loop.runs import check_run
from higs_cli.lti.models import modal_plant, random_collocated_modal
from higs_cli.plant import Implementation, Plant
from higs_cli.sim.scenarios import Scenario
from tests.loop.oracle import certificate_definite


def _plant(seed: int, collocated: bool) -> Plant:
    rng = np.random.default_rng(seed)
    if collocated:
        ss = random_collocated_modal(rng, int(rng.integers(1, 4)), 1, omega_range=(10.0, 300.0), zeta_range=(0.01, 0.1))
    else:  # a spillover-like plant: the highest mode's residue has the wrong sign
        w = np.sort(10 ** rng.uniform(1, 2.5, 3))
        phi = rng.uniform(0.5, 1.5, (1, 3))
        out = phi.copy()
        out[0, 2] *= -1
        ss = modal_plant(w, rng.uniform(0.01, 0.1, 3), phi, out)
    return Plant(name=f"random{seed}", ss=ss, implementation=Implementation(sample_rate_hz=None))


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), collocated=st.booleans(), engine=st.sampled_from(["discrete", "continuous"]),
       log_w=st.floats(-2, 2), frac=st.floats(0.2, 0.9))
def test_certificate_W_never_increases_along_runs(seed, collocated, engine, log_w, frac):
    from higs_cli.sim.continuous import simulate_continuous
    from higs_cli.sim.discrete import simulate_discrete

    plant = _plant(seed, collocated)
    ss = plant.ss
    wmin = float(np.min(np.abs(np.linalg.eigvals(ss.A))))
    wmax = float(np.max(np.abs(np.linalg.eigvals(ss.A))))
    G0 = float(-(ss.C @ np.linalg.solve(ss.A, ss.B))[0, 0])
    probe = Controller("higs", (0.5 / abs(G0),), (wmin,))
    imp = Implementation(sample_rate_hz=40 * wmax / (2 * np.pi), delay_samples=int(seed % 3))
    base = certify_loop(plant, probe, engine=engine, implementation=imp)
    c = base.certified_gain_scale
    if c is None:
        return  # nothing certified: nothing to check along runs
    ctrl = Controller("higs", (frac * c * 0.5 / abs(G0),), (wmin * 10 ** log_w,), implementation=imp)
    cert = certify_loop(plant, ctrl, engine=engine, implementation=imp, gain_range=False)
    assert cert.certified
    assert cert.plant_check.passed and certificate_definite(cert, ss) == (True, True)  # plant coordinates, 40 digits
    rng = np.random.default_rng(seed + 1)
    sc = Scenario(kind="initial", duration_s=min(8 * 2 * np.pi / wmin, 2.0), x0=tuple(rng.normal(size=ss.n_states)))
    if engine == "discrete":
        tr = simulate_discrete(ss, ctrl, sc, imp)
    else:
        tr = simulate_continuous(ss, ctrl, sc, output_dt=2 * np.pi / wmax / 20)
    res = check_run(cert, tr, ss=ss, omega_h=ctrl.omega_h, input_free=True)
    assert res["applicable"]
    assert not res["flagged"], res
    assert res["W_end"] < res["W0"]  # and it did decrease
