"""One answer: verdict, gain range and checks agree; every certificate holds in the plant's coordinates.

Independent references: PBH rank tests (the plants really are non-minimal), the SISO Popov oracle
and dense sweeps of He Z (tests/loop/oracle.py, its own frequency response code), and a 40-digit
Cholesky of both LMI matrices written from the formulas of docs/loop_certificate_proof.md
(:func:`tests.loop.oracle.certificate_definite`), on the published P in the plant file's coordinates.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import block_diag

from higs_cli.controller import Controller
from higs_cli.io.files import load_controller, load_plant
from higs_cli.loop import certify_loop
from higs_cli.lti.models import modal_plant
from higs_cli.plant import Implementation, Plant, StateSpace
from tests.loop.oracle import certificate_definite, he_z_min_eig, siso_popov_check


def _osc(w, z):
    return np.array([[0.0, 1.0], [-w * w, -2 * z * w]])


def _non_minimal(w_unctrl: float, w_unobs: float, zeta: float, spill: bool) -> StateSpace:
    """A mode at 10 rad/s, an uncontrollable one (B = 0 there), an unobservable one (C = 0 there) and,
    with ``spill``, a 1000 rad/s mode of the wrong sign (spillover)."""
    blocks = [_osc(10, 0.02), _osc(w_unctrl, zeta), _osc(w_unobs, zeta)] + ([_osc(1000, 0.01)] if spill else [])
    A = block_diag(*blocks)
    B = np.array([[0, 1, 0, 0, 0, 1.0] + ([0, 1.0] if spill else [])]).T
    C = np.array([[1, 0, 1, 0, 0, 0.0] + ([-0.02, 0.0] if spill else [])])
    return StateSpace(A, B, C, np.zeros((1, 1)))


def _ctrl(k) -> Controller:
    k = tuple(float(v) for v in np.atleast_1d(k))
    return Controller("higs" if len(k) == 1 else "multi_higs", k, tuple(10.0 for _ in k))


def _pbh_ranks(ss: StateSpace) -> tuple[int, int]:
    """(number of uncontrollable, number of unobservable) eigenvalues, by the PBH eigenvector test:
    w^* B = 0 for a left eigenvector w, C v = 0 for a right eigenvector v (relative to the norms)."""
    lam, V = np.linalg.eig(ss.A)
    W = np.linalg.inv(V).conj().T  # columns: left eigenvectors
    unc = sum(np.linalg.norm(W[:, i].conj() @ ss.B) < 1e-12 * np.linalg.norm(W[:, i]) * np.linalg.norm(ss.B)
              for i in range(lam.size))
    uno = sum(np.linalg.norm(ss.C @ V[:, i]) < 1e-12 * np.linalg.norm(V[:, i]) * np.linalg.norm(ss.C)
              for i in range(lam.size))
    return int(unc), int(uno)


def _dense(A):
    mags = np.abs(np.linalg.eigvals(A))
    return np.logspace(np.log10(mags.min()) - 3, np.log10(mags.max()) + 3, 100_001)


def assert_one_answer(res, ss: StateSpace) -> None:
    """A certified verdict: every check passes, the range is stated and >= 1, the published certificate
    passes the plant-coordinates re-check and the independent 40-digit Cholesky."""
    assert res.verdict == "certified", res.reason
    assert all(c.passed for c in res.checks), [c.name for c in res.checks if not c.passed]
    assert res.certified_gain_scale is not None and res.certified_gain_scale >= 1.0
    d = res.to_dict()
    pc = d["plant_coordinates"]
    assert pc is not None and pc["passed"] and pc["decrease_max_eig"] < 0 < pc["positivity_min_eig"]
    assert d["decrease_max_eig"] < 0 < d["P_min_eig"]
    assert certificate_definite(res, ss) == (True, True)


@pytest.mark.parametrize("w_unctrl, w_unobs, zeta, frac, spill", [
    (3.0, 1e4, 0.002, 0.9, True),     # before: "range 1.11" next to not_certified (Lyapunov step failed at 1)
    (3.0, 0.5, 0.002, 0.9, False),    # before: certified with certified_gain_scale null, a failed range check
])
def test_uncontrollable_and_unobservable_modes_one_answer(w_unctrl, w_unobs, zeta, frac, spill):
    ss = _non_minimal(w_unctrl, w_unobs, zeta, spill)
    assert _pbh_ranks(ss) == (2, 2)  # one uncontrollable and one unobservable mode (a conjugate pair each)
    G0 = float(-(ss.C @ np.linalg.solve(ss.A, ss.B))[0, 0])
    k = frac / G0
    # the minimal part passes the independent Popov oracle: a certificate exists (KYP, A Hurwitz)
    assert siso_popov_check(ss.A, ss.B, ss.C, k).certified
    res = certify_loop(Plant(name="nonminimal", ss=ss), _ctrl(k), engine="continuous")
    assert_one_answer(res, ss)
    assert res.certified_gain_scale < res.gain_mode_limit_scale  # and below the gain-mode instability
    lam = he_z_min_eig(ss.A, ss.B, ss.C, [k], res.tau, res.nu, np.append(_dense(ss.A), [0.0, np.inf]))
    assert lam.min() > 0


def test_four_decade_spillover_one_answer():
    """Modes from 1 to 1e4 rad/s with a spillover mode at 1000 rad/s (before: certified with a failed
    "P > 0" check, float64 round-off in the plant's coordinates)."""
    ss = _non_minimal(1.0, 1e4, 0.002, True)
    mags = np.abs(np.linalg.eigvals(ss.A))
    assert mags.max() / mags.min() >= 1e4 * 0.999
    G0 = float(-(ss.C @ np.linalg.solve(ss.A, ss.B))[0, 0])
    res = certify_loop(Plant(name="decades", ss=ss), _ctrl(0.5 / G0), engine="continuous")
    assert_one_answer(res, ss)


@pytest.mark.parametrize("engine, fs, delay", [("continuous", None, 0), ("discrete", 20000.0, 1),
                                                 ("discrete", 5000.0, 2)])
def test_two_modes_1e_10_apart_certified(engine, fs, delay):
    """Two modes 1e-10 rad/s apart, SPR margin 0.094: before, the continuous Lyapunov step failed."""
    ss = modal_plant(np.array([1000.0, 1000.0 + 1e-10]), np.array([0.02, 0.02]), np.array([[1.0, 0.5]]),
                     np.array([[1.0, 0.5]]))
    G0 = float(-(ss.C @ np.linalg.solve(ss.A, ss.B))[0, 0])
    k = 0.8 / G0
    assert siso_popov_check(ss.A, ss.B, ss.C, k).certified
    imp = Implementation(sample_rate_hz=fs, delay_samples=delay) if fs else None
    res = certify_loop(Plant(name="near", ss=ss), _ctrl(k), engine=engine, implementation=imp)
    if engine == "continuous":
        assert res.spr_margin == pytest.approx(0.094, abs=5e-4)
    assert_one_answer(res, ss)


def test_certificate_holding_only_in_modal_coordinates_is_undecided(monkeypatch):
    """The decision is the plant-coordinates re-check: when it fails (forced here), the verdict is
    undecided with the reason, never certified, and no gain range is claimed."""
    import higs_cli.loop.recheck as rc

    real = rc.continuous

    def failing(*args, **kw):
        out = real(*args, **kw)
        return rc.PlantCheck(abs(out.decrease_max_eig), out.positivity_min_eig, out.P_min_eig, out.precision)

    monkeypatch.setattr(rc, "continuous", failing)
    p, c = load_plant("mems_2dof"), load_controller("mems_2dof_paper")
    res = certify_loop(p, c, engine="continuous")
    assert res.verdict == "undecided"
    assert "plant's coordinates" in res.reason and res.certified_gain_scale is None and res.storage is None
    assert not res.to_dict()["plant_coordinates"]["passed"]


def test_oracle_refutes_a_broken_certificate(mems_plant, paper_controller):
    """The 40-digit oracle is not a rubber stamp: the certificate of K_h does not certify 1.8 K_h
    (beyond the gain-mode limit 1.727), nor with P negated."""
    import dataclasses

    res = certify_loop(mems_plant, paper_controller, engine="continuous", gain_range=False)
    assert certificate_definite(res, mems_plant.ss) == (True, True)
    big = dataclasses.replace(res, k_h=tuple(1.8 * k for k in res.k_h))
    assert certificate_definite(big, mems_plant.ss)[0] is False
    neg = dataclasses.replace(res, P=-res.P)
    assert certificate_definite(neg, mems_plant.ss) == (False, False)


@pytest.mark.parametrize("ratio", [1.0, 1.5, 4.0])
def test_derived_certificate_at_lower_gain_passes_the_oracle_continuous(mems_plant, paper_controller, ratio):
    """Item 4, continuous: the certificate at 1.5 K_h gives one at 1.5 K_h / ratio (closed form), which
    the independent 40-digit oracle accepts: the certified scales form an interval (0, r]."""
    import dataclasses

    from higs_cli.loop import lower_gain

    hi = dataclasses.replace(paper_controller, k_h=tuple(1.5 * k for k in paper_controller.k_h))
    res = certify_loop(mems_plant, hi, engine="continuous", gain_range=False)
    assert res.verdict == "certified"
    ma = res.multipliers_all
    tau, nu, tau_p, P = lower_gain.continuous(ratio, ma["tau"], ma["nu_s"], ma["tau_positivity"], res.P)
    low = dataclasses.replace(res, k_h=tuple(k / ratio for k in res.k_h),
                              multipliers_all={"tau": tau, "nu_s": nu, "tau_positivity": tau_p}, P=P)
    assert certificate_definite(low, mems_plant.ss) == (True, True)


@pytest.mark.parametrize("ratio", [1.3, 3.0])
def test_derived_certificate_at_lower_gain_passes_the_oracle_sampled(mems_plant, paper_controller, ratio):
    """Item 4, sampled (delay 1): the certificate at 1.3 K_h gives one at 1.3 K_h / ratio, W gaining
    mu (1 - 1/c) h_k^2 / (2 k); the independent oracle (its own ZOH and forms) accepts it."""
    import dataclasses

    from higs_cli.loop import lower_gain

    hi = dataclasses.replace(paper_controller, k_h=tuple(1.3 * k for k in paper_controller.k_h))
    res = certify_loop(mems_plant, hi, engine="discrete", implementation=Implementation(delay_samples=1),
                       gain_range=False)
    assert res.verdict == "certified"
    ma = res.multipliers_all
    k_low = np.asarray(res.k_h) / ratio
    a, b, mu, a_p, P = lower_gain.discrete(ratio, k_low, mems_plant.ss.n_states, ma["tau_sector_k"],
                                           ma["tau_sector_k1"], ma["nu_dissipation"], ma["tau_positivity"], res.P)
    low = dataclasses.replace(res, k_h=tuple(k_low), P=P, multipliers_all={
        "tau_sector_k": a, "tau_sector_k1": b, "nu_dissipation": mu, "tau_positivity": a_p})
    assert certificate_definite(low, mems_plant.ss) == (True, True)
