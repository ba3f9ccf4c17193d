"""Audit: the headline numbers of the MEMS example, recomputed by a second, independent method.

Everything used as a reference here is written from docs/theory.md (§2, §4, §5, §6 and §8) and the
docstrings of :mod:`higs_cli.sim.metrics`, with plain numpy/scipy: the ZOH by ``scipy.linalg.expm``,
the sampled loop as a Python ``for`` loop, the metrics from their documented definitions, the
describing function from the exponential (Deenen) form and by brute-force simulation of the
element, and G(jw) by a dense linear solve. The project's functions (``simulate``, ``design``,
``frequency_response``, ``describing_function``) and the ``higs`` CLI are only the things being
checked. Only ``load_plant``/``load_controller`` are used to read the files.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import minimize_scalar

from tests.conftest import CONFIGS, PLANTS

ROOT = Path(__file__).resolve().parents[1]
MEMS = PLANTS / "mems_2dof.yaml"
PAPER = CONFIGS / "mems_2dof_paper.yaml"

FS = 80_000.0          # the plant file's sample rate
T = 1.0 / FS
DURATION = 0.2
N_STEPS = int(round(DURATION * FS)) + 1      # samples t_k = k T, k = 0..16000
HALF = int(round(0.05 * FS))                 # 10 Hz, 50 % duty: 4000 samples on, 4000 off
AMP = 0.1


# ---------------------------------------------------------------- independent reference code
def ref_pulse(m: int) -> np.ndarray:
    """Pulse train by integer sample counting (on for k mod 8000 < 4000), all channels."""
    k = np.arange(N_STEPS)
    s = np.where((k % (2 * HALF)) < HALF, AMP, 0.0)
    return np.repeat(s[:, None], m, axis=1)


def ref_zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH from the exponential of the augmented matrix [[A, B], [0, 0]]."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * dt)
    return E[:n, :n], E[:n, n:]


def ref_loop(A, B, C, w, k_h=None, omega_h=None, delay=0, limit=np.inf):
    """Plain loop: x+ = Ad x + Bd u, y = C x, u = xh + w, xh+ = clip(xh + T wh e, 0 .. k_h e+).

    ``delay``: u_k = sat(xh_{k-delay}) + w_k (0 before the first output); ``limit``: the
    actuator clip of the controller output. Returns y (N, p), u (N, m), xh (N, m).
    ``k_h=None``: open loop (u = w).
    """
    Ad, Bd = ref_zoh(A, B, T)
    N, m = w.shape
    p = C.shape[0]
    x = np.zeros(A.shape[0])
    xh = np.zeros(m)
    Y, U, XH = np.zeros((N, p)), np.zeros((N, m)), np.zeros((N, m))
    closed = k_h is not None
    if closed:
        k_h, omega_h = np.asarray(k_h, float), np.asarray(omega_h, float)
    for k in range(N):
        y = C @ x
        XH[k] = xh
        if closed:
            h = XH[k - delay] if k >= delay else np.zeros(m)
            u = np.clip(h, -limit, limit) + w[k]
        else:
            u = w[k].copy()
        Y[k], U[k] = y, u
        x = Ad @ x + Bd @ u
        if closed:
            y1 = C @ x
            z = xh + T * omega_h * y          # integrate with e_k ...
            bound = k_h * y1                  # ... then project on [0, k_h e_{k+1}]
            xh = np.clip(z, np.minimum(0.0, bound), np.maximum(0.0, bound))
    return Y, U, XH


def ref_G0(A, B, C):
    return -C @ np.linalg.solve(A, B)


def ref_metrics(y: np.ndarray, w: np.ndarray, levels_of) -> list[dict]:
    """Metrics as documented in higs/sim/metrics.py (docstring), written from the text.

    Segments start where the sampled w changes; the level of a segment is the loop's DC steady
    state for its input; step = L_new - L_old (L_old = 0 before the first); settling: from the
    edge to the first sample after which |y - L| <= 2 % |step| until the next edge, worst edge;
    overshoot: max(0, sign(step)(y - L)) / |step| * 100, worst edge; IAE = sum |y - L| T;
    a pulse segment cut short by the end of the run is not measured; peak = max |y|.
    """
    N, p = y.shape
    starts = [0] + [k for k in range(1, N) if np.any(w[k] != w[k - 1])] + [N]
    out = []
    for i in range(p):
        st_worst, ov_worst, iae, prev = 0.0, 0.0, 0.0, 0.0
        for a, b in zip(starts[:-1], starts[1:]):
            L = levels_of(w[a])[i]
            dev = y[a:b, i] - L
            iae += np.abs(dev).sum() * T
            step = L - prev
            prev = L
            if b - a < HALF:           # truncated last segment (the run ends at the next edge)
                continue
            outside = [j for j in range(b - a) if abs(dev[j]) > 0.02 * abs(step)]
            st = (outside[-1] + 1) * T if outside else 0.0
            st_worst = max(st_worst, st)
            ov_worst = max(ov_worst, max(0.0, float(np.max(np.sign(step) * dev))) / abs(step) * 100)
        out.append({"peak": float(np.max(np.abs(y[:, i]))), "overshoot_pct": ov_worst,
                    "settling_time_s": st_worst, "iae": iae, "final_value": float(y[-1, i])})
    return out


def ref_closed_levels(G0, k_h):
    """Loop at rest in gain mode (u = K y + w): y = (I - G0 K)^-1 G0 w."""
    K = np.diag(k_h)
    Gcl = np.linalg.solve(np.eye(G0.shape[0]) - G0 @ K, G0)
    return lambda wv: Gcl @ wv


def ref_run(ss, k_h=None, omega_h=None):
    w = ref_pulse(ss.B.shape[1])
    Y, U, XH = ref_loop(ss.A, ss.B, ss.C, w, k_h, omega_h)
    G0 = ref_G0(ss.A, ss.B, ss.C)
    lev = (lambda wv: G0 @ wv) if k_h is None else ref_closed_levels(G0, k_h)
    return w, Y, U, XH, ref_metrics(Y, w, lev)


def ref_df_exp(k_h, omega_h, w):
    """Deenen et al. (ACC 2017) closed form, exponential form of docs/theory.md §5."""
    g = 2.0 * np.arctan(k_h * w / omega_h)
    e1, e2 = np.exp(-1j * g), np.exp(-2j * g)
    integ = g / np.pi + 1j * (e2 - 1) / (2 * np.pi) - 4j * (e1 - 1) / (2 * np.pi)
    gain = (np.pi - g) / np.pi + 1j * (e2 - 1) / (2 * np.pi)
    return omega_h / (1j * w) * integ + k_h * gain


def ref_df_brute(k_h, omega_h, w, n_per_period):
    """First harmonic of the sampled element (integrate-then-project) under e = sin(w t).

    One period from a zero crossing (the state is 0 there, so the response is periodic at
    once); rectangle-rule Fourier projection, exact for trigonometric sums over a full period.
    """
    dt = 2 * np.pi / w / n_per_period
    th = 2 * np.pi * np.arange(n_per_period + 1) / n_per_period
    e = np.sin(th).tolist()
    a = omega_h * dt
    x = 0.0
    u = [0.0] * n_per_period
    for k in range(n_per_period):
        u[k] = x
        z = x + a * e[k]
        bnd = k_h * e[k + 1]
        lo, hi = (0.0, bnd) if bnd >= 0 else (bnd, 0.0)
        x = lo if z < lo else (hi if z > hi else z)
    u = np.asarray(u)
    b1 = 2.0 * np.mean(u * np.sin(th[:-1]))
    a1 = 2.0 * np.mean(u * np.cos(th[:-1]))
    return b1 + 1j * a1


def ref_G(A, B, C, w):
    """G(jw) by a dense solve per frequency (4 states, damping ~1 %: well conditioned)."""
    n = A.shape[0]
    return np.array([C @ np.linalg.solve(1j * wk * np.eye(n) - A, B) for wk in np.atleast_1d(w)])


def ref_closed_mag(A, B, C, k_h, omega_h, w, i):
    G = ref_G(A, B, C, w)
    D = np.array([np.diag([ref_df_exp(k, o, wk) for k, o in zip(k_h, omega_h)]) for wk in np.atleast_1d(w)])
    Tcl = np.linalg.solve(np.eye(G.shape[1])[None] - G @ D, G)
    return np.abs(Tcl[:, i, i])


def ref_peak_db(mag_fn, f_hz):
    """Global max on a fine log grid, refined by a bounded scalar search around it."""
    mags = mag_fn(2 * np.pi * f_hz)
    j = int(np.argmax(mags))
    lo, hi = f_hz[max(j - 1, 0)], f_hz[min(j + 1, f_hz.size - 1)]
    r = minimize_scalar(lambda f: -mag_fn(2 * np.pi * np.array([f]))[0], bounds=(lo, hi),
                        method="bounded", options={"xatol": 1e-9 * hi})
    return 20 * np.log10(-r.fun), float(r.x)


# ---------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def plant():
    from higs_cli.io.files import load_plant
    return load_plant(MEMS)


@pytest.fixture(scope="module")
def paper():
    from higs_cli.io.files import load_controller
    return load_controller(PAPER)


@pytest.fixture(scope="module")
def cli_sim(tmp_path_factory):
    """The headline run exactly as a user gets it: `higs simulate ... --json --out`."""
    d = tmp_path_factory.mktemp("sim")
    subprocess.run([sys.executable, "-m", "higs_cli", "simulate", str(MEMS), "--controller", str(PAPER),
                    "--json", str(d / "out.json"), "--out", str(d / "run")], check=True,
                   capture_output=True, cwd=d)
    data = np.genfromtxt(d / "run" / "timeseries.csv", delimiter=",", names=True)
    return json.loads((d / "out.json").read_text()), data


@pytest.fixture(scope="module")
def ref_paper(plant, paper):
    return ref_run(plant.ss, paper.k_h, paper.omega_h)


@pytest.fixture(scope="module")
def ref_open(plant):
    return ref_run(plant.ss)


# ---------------------------------------------------------------- 1. sampled loop
def test_timeseries_csv_matches_plain_loop(cli_sim, ref_paper, ref_open):
    """CSV holds 10 significant digits: compare to 1e-9 of the output scale (round-off ~1e-15)."""
    _, data = cli_sim
    w, Y, U, XH, _ = ref_paper
    _, Yo, _, _, _ = ref_open
    assert data["t"].size == N_STEPS
    np.testing.assert_allclose(data["t"], np.arange(N_STEPS) * T, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(np.c_[data["w_x"], data["w_y"]], w)
    scale = np.max(np.abs(Y))
    for name, ref in [("y_closed", Y), ("u_closed", U), ("y_open", Yo)]:
        got = np.c_[data[name + "_x"], data[name + "_y"]]
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * scale, err_msg=name)
    np.testing.assert_allclose(np.c_[data["xh_h1"], data["xh_h2"]], XH, rtol=0, atol=1e-9 * scale)


def test_simulate_api_full_precision(plant, paper, ref_paper):
    """In full precision the two loops agree to round-off (stable loop, clip is continuous)."""
    from higs_cli.sim import simulate
    from higs_cli.sim.scenarios import Scenario

    res = simulate(plant, paper, Scenario(kind="pulse"))
    _, Y, U, _, _ = ref_paper
    np.testing.assert_allclose(res.closed_loop.y, Y, rtol=0, atol=1e-12 * np.max(np.abs(Y)))
    np.testing.assert_allclose(res.closed_loop.u, U, rtol=0, atol=1e-12 * np.max(np.abs(U)))


@pytest.mark.parametrize("delay,limit", [(1, None), (2, None), (0, 0.05), (1, 0.05)])
def test_delay_and_saturation_variants(plant, paper, delay, limit):
    """Computation delay and actuator limit (discrete.py docstring) against the plain loop."""
    from higs_cli.plant import Implementation
    from higs_cli.sim import simulate
    from higs_cli.sim.scenarios import Scenario

    imp = Implementation(sample_rate_hz=FS, delay_samples=delay,
                         output_limit=None if limit is None else (limit,))
    res = simulate(plant, paper, Scenario(kind="pulse"), implementation=imp)
    w = ref_pulse(2)
    Y, U, _ = ref_loop(plant.ss.A, plant.ss.B, plant.ss.C, w, paper.k_h, paper.omega_h,
                       delay=delay, limit=np.inf if limit is None else limit)
    np.testing.assert_allclose(res.closed_loop.y, Y, rtol=0, atol=1e-12 * np.max(np.abs(Y)))
    np.testing.assert_allclose(res.closed_loop.u, U, rtol=0, atol=1e-12 * np.max(np.abs(U)))


@pytest.mark.parametrize("loop", ["open_loop", "closed_loop"])
def test_metrics_match_documented_definitions(cli_sim, ref_paper, ref_open, loop):
    """Settling is quantized to samples: equal within one sample T. IAE/peak/overshoot: 1e-9 rel."""
    out, _ = cli_sim
    ref = (ref_open if loop == "open_loop" else ref_paper)[4]
    for got, r in zip(out["metrics"][loop], ref):
        assert got["settled"] is True and got["edges"] == 4
        assert abs(got["settling_time_s"] - r["settling_time_s"]) <= T * (1 + 1e-9)
        assert got["peak"] == pytest.approx(r["peak"], rel=1e-9)
        assert got["overshoot_pct"] == pytest.approx(r["overshoot_pct"], rel=1e-9)
        assert got["iae"] == pytest.approx(r["iae"], rel=1e-9)
        assert abs(got["final_value"] - r["final_value"]) <= 1e-12 * r["peak"]


def test_headline_closed_loop_numbers(ref_paper):
    """The printed table: x 0.359 / 59.2 % / 2.77 ms, y 0.278 / 61.9 % / 2.84 ms (paper design)."""
    mx, my = ref_paper[4]
    assert (round(mx["peak"], 3), round(mx["overshoot_pct"], 1), round(mx["settling_time_s"] / T)) == (0.359, 59.2, 222)
    assert (round(my["peak"], 3), round(my["overshoot_pct"], 1), round(my["settling_time_s"] / T)) == (0.278, 61.9, 227)


# ---------------------------------------------------------------- 2 + 3. design
@pytest.fixture(scope="module")
def designed(plant):
    from higs_cli.synthesis import design_controller as design
    from higs_cli.synthesis.options import DesignOptions
    return design(plant, DesignOptions())


def test_design_settling_rerun_independently(plant, designed, ref_paper):
    """The design's claimed score (worst settling, 1.35 ms) vs 2.84 ms for the paper's design."""
    ctrl = designed.controller
    ref = ref_run(plant.ss, ctrl.k_h, ctrl.omega_h)[4]
    worst = max(m["settling_time_s"] for m in ref)
    d = designed.to_dict()
    assert abs(worst - d["sweep"]["chosen"]["score"]) <= T * (1 + 1e-9)
    for i, m in enumerate(ref):
        assert abs(m["settling_time_s"] - d["sweep"]["chosen"]["settling_time_s"][i]) <= T * (1 + 1e-9)
        assert m["overshoot_pct"] == pytest.approx(d["sweep"]["chosen"]["overshoot_pct"][i], rel=1e-9)
        assert m["iae"] == pytest.approx(d["sweep"]["chosen"]["iae"][i], rel=1e-9)
    # the headline design printed by `higs design plants/mems_2dof.yaml`
    np.testing.assert_allclose(ctrl.k_h, [0.61431, 0.61431], rtol=1e-5)
    np.testing.assert_allclose(ctrl.omega_h, [6394.84, 6645.35], rtol=1e-6)  # FMA-free engine (same bits on every CPU)
    paper_worst = max(m["settling_time_s"] for m in ref_paper[4])
    assert round(worst / T) == 108 and round(paper_worst / T) == 227     # 1.35 ms vs 2.8375 ms


def test_design_gain_lmi_and_dc_factor(plant, designed):
    """K_h: margin eig(K^-1 - sym G0), DC-gain factor, and the max-min optimum (1 - 1/3)/lambda_max."""
    ss = plant.ss
    G0 = ref_G0(ss.A, ss.B, ss.C)
    G0s = (G0 + G0.T) / 2
    lam_max = float(np.linalg.eigvalsh(G0s).max())
    d = designed.to_dict()
    k = np.asarray(designed.controller.k_h)
    K = np.diag(k)
    margin = float(np.linalg.eigvalsh(np.linalg.inv(K) - G0s).min())
    assert d["lmi"]["margin"] == pytest.approx(margin, rel=1e-9)
    # documented (design/lmi.py): 1/(1 - lambda_max(K^1/2 sym G0 K^1/2)), the symmetric part as in the LMI
    Kr = np.diag(np.sqrt(k))
    factor = 1.0 / (1.0 - float(np.linalg.eigvalsh(Kr @ G0s @ Kr).max()))
    assert d["dc_gain_increase"] == pytest.approx(factor, rel=1e-12)
    # with the printed (slightly skew) G0 the true loop factor 1/(1 - lambda(G0 K)) differs by ~1e-8
    # (skew part 3e-5 of ||G0||, entering at second order): the same number for any practical use
    factor_skew = float(np.max(1.0 / (1.0 - np.linalg.eigvals(G0 @ K).real)))
    assert factor_skew == pytest.approx(factor, rel=1e-7)
    assert d["lmi"]["equal_gain_bound"] == pytest.approx(1.0 / lam_max, rel=1e-12)
    # max-min optimum: any diagonal K with min k_i = k contains kI, so the equal-gain bound is optimal;
    # with the DC-gain limit X = 3 it is (1 - 1/X)/lambda_max; the design takes 0.95 of it.
    # The design also imposes both constraints on certify's nearby NI plant, whose lambda_max is
    # 6.8e-7 larger here: so the optimum sits at most 1e-6 below the printed plant's bound.
    opt = (1.0 - 1.0 / 3.0) / lam_max
    np.testing.assert_allclose(d["lmi"]["optimum_loop_gain"], [opt, opt], rtol=1e-6)
    assert max(d["lmi"]["optimum_loop_gain"]) <= opt * (1 + 1e-12)
    np.testing.assert_allclose(d["lmi"]["static_gain_closed_loop"], np.linalg.solve(np.eye(2) - G0 @ K, G0), rtol=1e-10)
    np.testing.assert_allclose(k, 0.95 * opt, rtol=1e-6)
    # at the optimum the DC constraint K^-1 - G0s/(1 - 1/3) >= 0 is active (lambda_min = 0)
    act = np.linalg.eigvalsh(np.eye(2) / opt - G0s / (1 - 1 / 3)).min()
    assert abs(act) < 1e-12 * (1 / opt)


def test_paper_gain_margin_and_dc_factors(cli_sim, paper, plant):
    """docs/theory.md §8: eig(K^-1 - sym G0) = 0.749, 0.773; factors 2.15, 2.38 (printed by simulate)."""
    ss = plant.ss
    G0 = ref_G0(ss.A, ss.B, ss.C)
    K = np.diag(paper.k_h)
    ev = np.linalg.eigvalsh(np.linalg.inv(K) - (G0 + G0.T) / 2)
    np.testing.assert_allclose(ev, [0.749, 0.773], atol=6e-4)
    fac = np.sort(1.0 / (1.0 - np.linalg.eigvals(G0 @ K).real))
    out, _ = cli_sim
    np.testing.assert_allclose(out["dc_gain_change"]["factors"], fac, rtol=1e-10)
    np.testing.assert_allclose(out["dc_gain_change"]["closed_loop"], np.linalg.solve(np.eye(2) - G0 @ K, G0), rtol=1e-10)


# ---------------------------------------------------------------- 4. DF closed-loop peaks
def test_df_resonance_peak_reduction(plant, paper):
    """12.62 dB (x), 12.47 dB (y); the refined peaks agree to 1e-6 dB (both refine off-grid)."""
    from higs_cli.freq.loop import frequency_response

    ss = plant.ss
    fr = frequency_response(plant, paper)
    assert fr.responses[0].source == "model"
    rows = {r.channel: r.to_dict() for r in fr.responses[0].peaks}
    f = np.geomspace(100.0, 20e3, 4000)
    for i, ch in enumerate(["x", "y"]):
        ol_db, ol_f = ref_peak_db(lambda w: np.abs(ref_G(ss.A, ss.B, ss.C, w)[:, i, i]), f)  # noqa: B023
        cl_db, cl_f = ref_peak_db(lambda w: ref_closed_mag(ss.A, ss.B, ss.C, paper.k_h, paper.omega_h, w, i), f)  # noqa: B023
        r = rows[ch]
        assert r["open_loop_peak_db"] == pytest.approx(ol_db, abs=1e-6)
        assert r["closed_loop_peak_db"] == pytest.approx(cl_db, abs=1e-6)
        assert r["open_loop_peak_hz"] == pytest.approx(ol_f, rel=1e-4)   # flat top: f is loosely fixed
        assert r["closed_loop_peak_hz"] == pytest.approx(cl_f, rel=1e-3)
        assert r["reduction_db"] == pytest.approx(ol_db - cl_db, abs=2e-6)
    assert round(rows["x"]["reduction_db"], 2) == 12.62 and round(rows["y"]["reduction_db"], 2) == 12.47


# ---------------------------------------------------------------- 5. DF closed form vs brute force
@pytest.mark.parametrize("ratio", [0.1, 1.0, 10.0])
def test_df_closed_form_vs_brute_force(ratio):
    """Brute force: the sampled element at N = 1e6 and 2e6 samples per period (1e7 and 2e7 Hz for
    a 10 Hz input). Its error is first order, ~2.3/N (docs/theory.md §6): measured 2.2e-6 at N = 1e6 for
    ratio 1, halving at 2N. Checked: (a) the error ratio is 2 +- 2 %, (b) the Richardson value
    2 D(2N) - D(N) matches the closed form to 1e-9 relative (measured 3e-12 .. 2e-11)."""
    from higs_cli.freq.element import describing_function

    k_h, w = 0.6, 2 * np.pi * 10.0
    omega_h = k_h * w / ratio
    got = complex(describing_function(k_h, omega_h, np.array([w]))[0])
    exact = complex(ref_df_exp(k_h, omega_h, w))
    assert abs(got - exact) <= 1e-12 * abs(exact)
    b1 = ref_df_brute(k_h, omega_h, w, 1_000_000)
    b2 = ref_df_brute(k_h, omega_h, w, 2_000_000)
    e1, e2 = abs(got - b1) / abs(exact), abs(got - b2) / abs(exact)
    assert e1 < 5e-6 and e1 / e2 == pytest.approx(2.0, rel=0.02), (e1, e2)
    assert abs(got - (2 * b2 - b1)) <= 1e-9 * abs(exact), (got, 2 * b2 - b1)


def test_df_closed_form_vs_exponential_form_wide_range():
    """Project's real form vs the exponential form over k_h w/omega_h = 0.03 .. 1000. The
    exponential form cancels at low ratio (Im D ~ -2 t^2 k_h/(3 pi) from O(1) terms), so the
    tolerance is 1e-13 / t^2 relative on Im; plus the limits D -> k_h and 1.619 omega_h/w, -38.146 deg."""
    from higs_cli.freq.element import describing_function

    k_h, omega_h = 0.7, 1000.0
    t = np.geomspace(0.03, 1000.0, 200)
    w = t * omega_h / k_h
    got = describing_function(k_h, omega_h, w)
    ref = ref_df_exp(k_h, omega_h, w)
    np.testing.assert_allclose(got.real, ref.real, rtol=1e-11)
    assert np.all(np.abs(got.imag - ref.imag) <= 1e-13 * k_h / t ** 2 + 1e-11 * np.abs(ref.imag))
    lo = complex(describing_function(k_h, omega_h, np.array([1e-6]))[0])
    assert abs(lo - k_h) < 1e-8
    wh = 1e9
    hi = complex(describing_function(k_h, omega_h, np.array([wh]))[0]) * wh / omega_h
    assert abs(hi) == pytest.approx(math.hypot(1, 4 / math.pi), rel=1e-5)
    assert math.degrees(math.atan2(hi.imag, hi.real)) == pytest.approx(-38.146, abs=1e-3)


def ref_df_longrun(k_h, omega_h, w, fs, M):
    """Sampled element driven for M samples at a frequency not commensurate with fs; first harmonic
    by projection over a whole number of periods (the long-run average over sample offsets)."""
    T = 1.0 / fs
    th = w * T * np.arange(M + 1)
    e = np.sin(th).tolist()
    a, x, u = omega_h * T, 0.0, [0.0] * M
    for k in range(M):
        u[k] = x
        z = x + a * e[k]
        bnd = k_h * e[k + 1]
        lo, hi = (0.0, bnd) if bnd >= 0 else (bnd, 0.0)
        x = lo if z < lo else (hi if z > hi else z)
    n = int(np.floor(M * w * T / (2 * np.pi)) * 2 * np.pi / (w * T))
    u, th = np.asarray(u[:n]), th[:n]
    return 2 * np.mean(u * np.sin(th)) + 2j * np.mean(u * np.cos(th))


@pytest.mark.parametrize("ratio", [1.0, 5.0])
def test_sampled_df_vs_long_run_average(ratio):
    """sampled_df (offset average) vs a 1e6-sample run at 80 kHz, ~3041 Hz (26 samples/period).
    The long-run average of a quasi-periodic response converges slowly: measured agreement
    2e-7 .. 4e-7 relative, tolerance 2e-6. The sampled DF is 6-7 % below the continuous one there."""
    from higs_cli.freq.element import sampled_df

    fs, k_h = 80_000.0, 0.6
    w = 2 * np.pi * 3000.0 * 1.0137
    omega_h = k_h * w / ratio
    got = complex(sampled_df(k_h, omega_h, np.array([w]), fs)[0])
    ref = ref_df_longrun(k_h, omega_h, w, fs, 1_000_000)
    assert abs(got - ref) <= 2e-6 * abs(ref), (got, ref)
