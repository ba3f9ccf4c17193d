"""Quasi-linear HIGS loop: closed loop, MEMS peak reduction, eigenloci, FRD-only plants, tuning."""

from __future__ import annotations

import numpy as np
import pytest

from higs_cli.controller import Controller
from higs_cli.freq import element as E
from higs_cli.freq import loop as F
from higs_cli.io.files import load_plant
from higs_cli.lti import freqresp
from higs_cli.plant import Plant, StateSpace


def direct_G(ss: StateSpace, w: np.ndarray) -> np.ndarray:
    """G(jw) by a plain dense solve per frequency (independent of the Hessenberg route)."""
    n = ss.A.shape[0]
    return np.array([ss.C @ np.linalg.solve(1j * wi * np.eye(n) - ss.A, ss.B) + ss.D for wi in w])


def cl_2x2(G: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(I - G diag(d))^-1 G by the explicit 2x2 inverse."""
    M = np.eye(2)[None] - G * d[:, None, :]
    det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
    inv = np.stack([np.stack([M[:, 1, 1], -M[:, 0, 1]], -1), np.stack([-M[:, 1, 0], M[:, 0, 0]], -1)], 1) / det[:, None, None]
    return inv @ G


def mems_dfs(ctrl, w):
    return np.stack([E.describing_function_complex_form(k, wh, w) for k, wh in zip(ctrl.k_h, ctrl.omega_h)], -1)


def test_closed_loop_of_a_linear_gain_matches_state_space(mems_plant):
    ss = mems_plant.ss
    K = np.diag([0.3, 0.45])
    w = np.logspace(2, 5.5, 400)
    T = F.closed_loop_response(freqresp(ss, w), np.broadcast_to(K, (w.size, 2, 2)))
    # u = K y + d in positive feedback: x' = (A + B K C) x + B d
    T_ss = freqresp(StateSpace(ss.A + ss.B @ K @ ss.C, ss.B, ss.C, ss.D), w)
    assert np.max(np.abs(T - T_ss) / np.abs(T_ss).max(axis=(1, 2))[:, None, None]) < 1e-9


def test_mems_resonance_peaks_drop_and_match_independent_recomputation(mems_plant, paper_controller):
    res = F.frequency_response(mems_plant, paper_controller)
    (r,) = res.responses
    assert r.source == "model"
    ss = mems_plant.ss
    for i, p in enumerate(r.peaks):
        assert p.reduction_db > 10.0  # the multi-HIGS damps both axes (about 12.5 dB each)
        for f0, db, closed in ((p.open_loop_peak_hz, p.open_loop_peak_db, False),
                               (p.closed_loop_peak_hz, p.closed_loop_peak_db, True)):
            span = 0.005 if not closed else 0.05
            w = 2 * np.pi * f0 * np.linspace(1 - span, 1 + span, 20001)
            G = direct_G(ss, w)
            H = cl_2x2(G, mems_dfs(paper_controller, w)) if closed else G
            assert db == pytest.approx(20 * np.log10(np.abs(H[:, i, i]).max()), abs=1e-4)
        # the peaks are global maxima: nothing higher anywhere on an independent wide grid
        w = 2 * np.pi * np.logspace(1, 4.6, 3000)
        G = direct_G(ss, w)
        assert 20 * np.log10(np.abs(G[:, i, i]).max()) <= p.open_loop_peak_db + 1e-9
        T = cl_2x2(G, mems_dfs(paper_controller, w))
        assert 20 * np.log10(np.abs(T[:, i, i]).max()) <= p.closed_loop_peak_db + 1e-9
        # the DC gain rises in positive feedback by about 1/(1 - lambda(G0 K)) (docs/theory.md §8)
        assert p.closed_loop_dc_db > p.open_loop_dc_db + 5
    e = r.eigenloci
    assert e.passed and 0.1 < e.min_distance < 0.3
    w = 2 * np.pi * np.logspace(1, 4.6, 6000)
    G = direct_G(ss, w)
    lam = np.linalg.eigvals(G * mems_dfs(paper_controller, w)[:, None, :])
    assert np.abs(1 - lam).min() >= e.min_distance - 1e-9
    assert np.abs(1 - lam).min() == pytest.approx(e.min_distance, rel=1e-3)


def test_sampled_loop_approaches_continuous_at_high_rate(mems_plant, paper_controller):
    # sampled HIGS + ZOH -> continuous HIGS as T -> 0, at first order in T
    from higs_cli.plant import Implementation

    cont = F.frequency_response(mems_plant, paper_controller, points=200).responses[0]
    errs = []
    for fs in (1.6e6, 6.4e6):
        fast = Controller("multi_higs", paper_controller.k_h, paper_controller.omega_h,
                          implementation=Implementation(sample_rate_hz=fs))
        samp = F.frequency_response(mems_plant, fast, sampled=True, points=200).responses[0]
        assert np.array_equal(samp.omega_rad_s, cont.omega_rad_s)
        errs.append(np.max(np.abs(samp.closed_loop - cont.closed_loop)) / np.max(np.abs(cont.closed_loop)))
    assert errs[1] < 0.015 and errs[0] / errs[1] == pytest.approx(4.0, rel=0.15)


def write_frd_plant(tmp_path, ss, f_hz, name="frd_only"):
    G = freqresp(ss, 2 * np.pi * f_hz)
    p = ss.C.shape[0]
    cols, data = ["frequency"], [f_hz]
    for i in range(p):
        for j in range(p):
            cols += [f"G{i + 1}{j + 1}_re", f"G{i + 1}{j + 1}_im"]
            data += [G[:, i, j].real, G[:, i, j].imag]
    np.savetxt(tmp_path / "data.csv", np.column_stack(data), delimiter=",", header=",".join(cols), comments="")
    (tmp_path / "plant.yaml").write_text(f"name: {name}\nfrd:\n  file: data.csv\n  frequency_unit: Hz\n")
    return tmp_path / "plant.yaml"


def test_frd_only_plant_matches_model(tmp_path, mems_plant, paper_controller):
    f = np.unique(np.concatenate([np.logspace(2, np.log10(25000), 3000), np.linspace(3600, 3720, 1201)]))
    plant = load_plant(write_frd_plant(tmp_path, mems_plant.ss, f))
    assert plant.ss is None
    frd = F.frequency_response(plant, paper_controller).responses
    model = F.frequency_response(mems_plant, paper_controller).responses[0]
    assert [r.source for r in frd] == ["frd"]
    for a, b in zip(frd[0].peaks, model.peaks):
        assert a.open_loop_peak_db == pytest.approx(b.open_loop_peak_db, abs=0.01)
        assert a.closed_loop_peak_db == pytest.approx(b.closed_loop_peak_db, abs=0.01)
        assert a.reduction_db == pytest.approx(b.reduction_db, abs=0.02)
    assert frd[0].eigenloci.min_distance == pytest.approx(model.eigenloci.min_distance, abs=1e-3)


def siso_mode(wn=2 * np.pi * 1000, zeta=0.01, gain=1.0):
    A = np.array([[0.0, 1.0], [-wn ** 2, -2 * zeta * wn]])
    return StateSpace(A, np.array([[0.0], [gain * wn ** 2]]), np.array([[1.0, 0.0]]), np.zeros((1, 1)))


def test_tune_omega_frd_siso_against_a_fine_scan(tmp_path):
    ss = siso_mode()
    f = np.logspace(1, 4, 4000)
    plant = load_plant(write_frd_plant(tmp_path, ss, f))
    k = 0.5
    tun = F.tune_omega_frd(plant, [k], "higs")
    assert tun.source == "frd" and "not a stability or performance guarantee" in tun.note
    w = 2 * np.pi * f
    G = freqresp(ss, w)[:, 0, 0]
    ol = np.abs(G).max()

    def score(wh):
        T = G / (1 - G * E.describing_function(k, wh, w))
        return 20 * np.log10(np.abs(T).max() / ol)

    scan = np.logspace(np.log10(2 * np.pi * 1000 * 10 ** -1.5), np.log10(2 * np.pi * 1000 * 10 ** 0.5), 2000)
    best = min(score(v) for v in scan)
    assert tun.score_db == pytest.approx(score(tun.omega_h[0]), abs=1e-9)
    assert tun.score_db <= best + 0.02
    assert tun.score_db < -10  # a lightly damped mode gets real damping


def test_tune_omega_frd_mimo_beats_paper_choice(mems_plant, paper_controller):
    tun = F.tune_omega_frd(mems_plant, paper_controller.k_h, "multi_higs")
    assert tun.source == "model" and len(tun.omega_h) == 2
    paper = F.frequency_response(mems_plant, paper_controller, points=1500).responses[0].peaks
    worst_paper = max(p.closed_loop_peak_db - p.open_loop_peak_db for p in paper)
    assert tun.score_db <= worst_paper + 1e-6
    bw = F.tune_omega_frd(mems_plant, paper_controller.k_h, "multi_higs", objective="bandwidth",
                          bandwidth_hz=1e6)
    assert not bw.target_met


def test_cascade_controller_uses_cascade_df():
    ss = siso_mode()
    plant = Plant(name="mode", ss=ss)
    ctrl = Controller("cascade_higs", (0.8, 0.5), (2000.0, 3000.0))
    r = F.frequency_response(plant, ctrl, points=60).responses[0]
    assert np.allclose(r.df[:, 0, 0], E.cascade_df(0.8, 0.5, 2000.0, 3000.0, r.omega_rad_s), rtol=1e-12)
    G = freqresp(ss, r.omega_rad_s)[:, 0, 0]
    assert np.allclose(r.closed_loop[:, 0, 0], G / (1 - G * r.df[:, 0, 0]), rtol=1e-10)


def test_tuning_rejects_bad_requests(mems_plant):
    from higs_cli.errors import InputError

    with pytest.raises(InputError):
        F.tune_omega_frd(mems_plant, [0.5], "multi_higs")
    with pytest.raises(InputError):
        F.tune_omega_frd(mems_plant, [0.5, 0.5], "cascade_higs")
    with pytest.raises(InputError):
        F.tune_omega_frd(mems_plant, [0.5, 0.5], "multi_higs", objective="bandwidth")


def test_eigenloci_check_fails_near_the_dc_limit(tmp_path):
    # k_h G(0) = 0.95 with a slow integrator: the DF is about k_h at low frequency, lambda -> 0.95
    ss = siso_mode()
    plant = Plant(name="mode", ss=ss)
    ctrl = Controller("higs", (0.95,), (1e4,))
    res = F.frequency_response(plant, ctrl, points=300)
    e = res.responses[0].eigenloci
    assert not e.passed and not res.passed
    w = np.concatenate([np.logspace(1, 5, 20000), res.responses[0].omega_rad_s])
    lam = direct_G(ss, w)[:, 0, 0] * E.describing_function_complex_form(0.95, 1e4, w)
    assert np.abs(1 - lam).min() >= e.min_distance - 1e-12
    assert e.min_distance == pytest.approx(np.abs(1 - lam).min(), rel=1e-6)
    assert e.min_distance < 0.051


@pytest.mark.parametrize("k", [0.5, 0.9, 1.5, 3.0])
def test_net_turns_count_unstable_poles_of_a_gain_loop(k):
    # omega_h huge: the DF is the gain k over the grid, and the generalized Nyquist count of
    # det(I - G k) (doubled for negative frequencies) equals the unstable poles of A + B k C
    ss = siso_mode()
    plant = Plant(name="mode", ss=ss)
    res = F.frequency_response(plant, Controller("higs", (k,), (1e12,)), points=2000)
    e = res.responses[0].eigenloci
    unstable = int(np.sum(np.linalg.eigvals(ss.A + ss.B * k @ ss.C).real > 0))
    assert round(2 * abs(e.net_turns)) == unstable
    assert e.passed == (unstable == 0 and e.min_distance > 0.1)


def test_plant_with_model_and_frd_gives_both_responses(tmp_path):
    ss = siso_mode()
    f = np.logspace(1, 4, 3000)
    write_frd_plant(tmp_path, ss, f)
    wn = 2 * np.pi * 1000
    (tmp_path / "both.yaml").write_text(
        "name: both\nstate_space:\n"
        f"  A: [[0, 1], [{-wn ** 2!r}, {-0.02 * wn!r}]]\n  B: [[0], [{wn ** 2!r}]]\n  C: [[1, 0]]\n"
        "frd:\n  file: data.csv\n")
    res = F.frequency_response(load_plant(tmp_path / "both.yaml"), Controller("higs", (0.5,), (3000.0,)))
    assert [r.source for r in res.responses] == ["model", "frd"]
    m, d = res.responses[0].peaks[0], res.responses[1].peaks[0]
    assert d.reduction_db == pytest.approx(m.reduction_db, abs=0.05) and m.reduction_db > 5
    assert res.responses[0].omega_rad_s[0] >= 2 * np.pi * 10 * (1 - 1e-12)  # model grid follows the data range
