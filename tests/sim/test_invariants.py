"""Invariants along runs: the sector and the sampled dissipation inequality on random NI loops
(hypothesis), and the closed-loop storage W with a closed-form NI certificate."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from higs_cli.controller import Controller
from higs_cli.lti import dc_gain
from higs_cli.lti.models import random_collocated_modal
from higs_cli.plant import Implementation, Plant
from higs_cli.sim import Scenario, simulate
from higs_cli.sim.discrete import simulate_discrete
from higs_cli.sim.invariants import check_invariants


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2 ** 31), ports=st.integers(1, 3), modes=st.integers(1, 4),
       k_frac=st.floats(0.05, 0.95), w_scale=st.floats(0.01, 100.0), samples_per_fast=st.floats(4.0, 200.0),
       delay=st.integers(0, 2), kind=st.sampled_from(["pulse", "sine", "chirp"]))
def test_sector_and_dissipation_hold_on_random_loops(seed, ports, modes, k_frac, w_scale, samples_per_fast,
                                                    delay, kind):
    rng = np.random.default_rng(seed)
    ss = random_collocated_modal(rng, modes, ports, omega_range=(10.0, 1000.0), zeta_range=(1e-3, 0.2))
    G0 = dc_gain(ss)
    kmax = 1 / max(np.max(np.linalg.eigvalsh(0.5 * (G0 + G0.T))), 1e-12)
    k_h = tuple(float(k_frac * kmax * rng.uniform(0.5, 1.0)) for _ in range(ports))
    w_fast = float(np.max(np.abs(np.linalg.eigvals(ss.A))))
    omega_h = tuple(float(w_scale * w_fast * rng.uniform(0.5, 2)) for _ in range(ports))
    ctrl = Controller("multi_higs" if ports > 1 else "higs", k_h, omega_h)
    fs = samples_per_fast * w_fast / (2 * np.pi)
    sc = Scenario(kind=kind, duration_s=min(300 / fs * 10, 50 / w_fast * 20), frequency_hz=w_fast / 40,
                  f1_hz=w_fast / 3)
    tr = simulate_discrete(ss, ctrl, sc, Implementation(fs, delay_samples=delay))
    # a sampled loop with delay may diverge; the invariants must hold up to the cut all the same
    inv = check_invariants(tr, ss, ctrl)
    assert inv["sector_max_violation"] == 0.0
    assert inv["dissipation_relative_violation"] <= 1e-12


def _plant_with_certificate():
    """Collocated modal plant q'' + 2 z w q' + w^2 q = phi^T u, y = phi q: Y = blockdiag(1/w^2, 1) per mode."""
    from higs_cli.lti.models import modal_plant

    omega = np.array([300.0, 900.0])
    zeta = np.array([0.02, 0.05])
    phi = np.array([[1.0, 0.4], [0.3, 1.0]])
    ss = modal_plant(omega, zeta, phi)
    Y = np.diag(np.ravel([[1 / w ** 2, 1.0] for w in omega]))
    # check the certificate independently (NI lemma): Y > 0, A Y + Y A^T <= 0, B + A Y C^T = 0
    assert np.all(np.linalg.eigvalsh(Y) > 0)
    assert np.max(np.linalg.eigvalsh(ss.A @ Y + Y @ ss.A.T)) <= 1e-12
    assert np.max(np.abs(ss.B + ss.A @ Y @ ss.C.T)) <= 1e-12 * np.max(np.abs(ss.B))
    return ss, Y


def test_storage_w_never_increases_in_the_continuous_loop():
    """The paper's theorem (initial state, no input, continuous loop): W nonincreasing."""
    ss, Y = _plant_with_certificate()
    G0 = dc_gain(ss)
    k = 0.6 / np.max(np.linalg.eigvalsh(0.5 * (G0 + G0.T)))
    ctrl = Controller("multi_higs", (k, k), (200.0, 250.0))
    plant = Plant(name="modal", ss=ss, implementation=Implementation(50000))
    x0 = (1e-3, 0.0, -5e-4, 0.2)
    r = simulate(plant, ctrl, Scenario(kind="initial", duration_s=0.05, x0=x0), engine="continuous", certificate_Y=Y)
    inv = r.invariants
    assert inv["storage_W_theorem_applies"] is True
    W0 = 0.5 * np.asarray(x0) @ np.linalg.solve(Y, x0)     # x_h(0) = 0
    assert abs(inv["storage_W_start"] - W0) < 1e-12 * W0
    assert inv["storage_W_relative_max_increase"] < 1e-6
    assert inv["storage_W_end"] < 0.5 * inv["storage_W_start"]


def test_storage_w_is_reported_for_the_sampled_loop():
    """No theorem for the sampled loop: W is reported (start, end, largest increase) and labelled so."""
    ss, Y = _plant_with_certificate()
    ctrl = Controller("multi_higs", (0.5, 0.5), (200.0, 250.0))
    plant = Plant(name="modal", ss=ss, implementation=Implementation(50000))
    x0 = (1e-3, 0.0, -5e-4, 0.2)
    r = simulate(plant, ctrl, Scenario(kind="initial", duration_s=0.05, x0=x0), certificate_Y=Y)
    inv = r.invariants
    assert inv["storage_W_theorem_applies"] is False and "not covered" in inv["storage_W_note"]
    assert abs(inv["storage_W_start"] - 0.5 * np.asarray(x0) @ np.linalg.solve(Y, x0)) < 1e-12 * inv["storage_W_start"]
    assert inv["storage_W_end"] < inv["storage_W_start"]       # it still decays overall at 50 kHz
    assert inv["storage_W_max_increase"] >= 0.0
