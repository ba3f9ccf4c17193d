"""The quasi-linear (describing-function) HIGS loop in the frequency domain.

Positive feedback, ``u = HIGS(y) + d``: replacing the HIGS by its describing function ``D(jw)``
gives ``y = (I - G(jw) D(jw))^-1 G(jw) d`` (docs/theory.md §5). Everything here is a
first-harmonic approximation: it predicts resonance damping well, but it is not a stability
proof (the stability results are the NI theorems, docs/theory.md §4).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from higs_cli.controller import Controller
from higs_cli.display import Display
from higs_cli.errors import ArgumentError, InputError
from higs_cli.plant import Plant

DF_NOTE = ("describing-function (first-harmonic, quasi-linear) argument: it predicts the loop's "
           "frequency response, it is not a stability or performance guarantee")


# ------------------------------------------------------------------ results
@dataclass(frozen=True)
class PeakRow:
    """Resonance peak of one diagonal channel, open vs describing-function closed loop."""

    channel: str
    open_loop_peak_hz: float
    open_loop_peak_db: float
    closed_loop_peak_hz: float
    closed_loop_peak_db: float
    reduction_db: float
    open_loop_dc_db: float      # at the lowest evaluated frequency (FRD data have no DC point)
    closed_loop_dc_db: float

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class EigenlociCheck:
    """Distance of the eigenvalue loci of ``G(jw) D(jw)`` from the critical point 1.

    ``net_turns`` is the phase change of ``det(I - G D)`` over the grid in turns (generalized
    Nyquist, positive frequencies): about 0 when the quasi-linear loop does not encircle 1. It is
    trustworthy when ``max_phase_step_deg`` (largest change between grid points) is small:
    the grid is refined where a step exceeds :data:`MAX_WINDING_STEP_DEG` when the loop can be
    evaluated off the grid; otherwise ``winding_verified`` is False and the check does not pass.
    """

    min_distance: float
    at_hz: float
    eigenvalue: complex
    clearance: float
    net_turns: float
    max_phase_step_deg: float
    passed: bool
    winding_verified: bool = True

    def to_dict(self) -> dict[str, Any]:
        return {"name": "eigenloci_clear_of_1", "min_distance": self.min_distance, "at_hz": self.at_hz,
                "eigenvalue": self.eigenvalue, "clearance": self.clearance, "net_turns": self.net_turns,
                "max_phase_step_deg": self.max_phase_step_deg, "winding_verified": self.winding_verified,
                "passed": self.passed}


@dataclass(frozen=True)
class LoopResponse:
    """Open and DF closed loop on one frequency grid, from the model or from the FRD data."""

    source: str
    omega_rad_s: np.ndarray
    open_loop: np.ndarray
    df: np.ndarray
    closed_loop: np.ndarray
    peaks: tuple[PeakRow, ...]
    eigenloci: EigenlociCheck

    def to_dict(self) -> dict[str, Any]:
        return {"source": self.source, "frequency_hz": self.omega_rad_s / (2 * np.pi),
                "peaks": list(self.peaks), "eigenloci": self.eigenloci,
                "open_loop": self.open_loop, "closed_loop": self.closed_loop}


@dataclass(frozen=True, repr=False)
class FreqResult(Display):
    """What ``higs freq`` computes for one plant and controller.

    Attributes
    ----------
    responses : tuple of LoopResponse
        Per data source (model, FRD): open loop, describing function, DF closed loop, peak table
        and eigenloci check.
    df_kind : str
        Which describing function was used (continuous closed form, sampled, cascade).
    passed : bool
        Every eigenvalue locus of ``G D`` stays clear of 1.
    """

    plant: str
    channels: tuple[str, ...]
    controller: dict[str, Any]
    df_kind: str
    sample_rate_hz: float | None
    responses: tuple[LoopResponse, ...]
    note: str = DF_NOTE
    omitted: tuple[str, ...] = ()  # per source: which points lie at or above Nyquist (sampled DF only)

    @property
    def passed(self) -> bool:
        return all(r.eigenloci.passed for r in self.responses)

    def to_dict(self) -> dict[str, Any]:
        return {"plant": self.plant, "channels": list(self.channels), "controller": self.controller,
                "df_kind": self.df_kind, "sample_rate_hz": self.sample_rate_hz, "passed": self.passed,
                "responses": list(self.responses), "note": self.note, "omitted_above_nyquist": list(self.omitted)}


# ------------------------------------------------------------------ building blocks
def closed_loop_response(G: np.ndarray, Dh: np.ndarray) -> np.ndarray:
    """``(I - G D)^-1 G`` per frequency (positive feedback); G, Dh are ``(nf, p, p)``."""
    G = np.asarray(G, dtype=complex)
    eye = np.eye(G.shape[-1])[None]
    return np.linalg.solve(eye - G @ np.asarray(Dh, dtype=complex), G)


def controller_df(ctrl: Controller, omega: np.ndarray, *, sample_rate_hz: float | None = None,
                  delay_samples: int = 0) -> np.ndarray:
    """The controller's describing function ``(nf, c, c)``.

    With ``sample_rate_hz`` the sampled HIGS is used, followed by the zero-order hold
    ``(1 - e^{-jwT})/(jwT)`` and ``delay_samples`` of computation delay (first harmonic only).
    """
    from higs_cli.freq.element import cascade_df, multi_df, sampled_df

    w = np.asarray(omega, dtype=float)
    if ctrl.type == "cascade_higs":
        if sample_rate_hz:
            raise InputError(ctrl.source_file or "controller", "implementation.sample_rate_hz",
                             "the sampled describing function is available for higs and multi_higs only")
        k1, k2 = ctrl.k_h
        w1, w2 = ctrl.omega_h
        return cascade_df(k1, k2, w1, w2, w)[:, None, None]
    if not sample_rate_hz:
        return multi_df(ctrl.k_h, ctrl.omega_h, w)
    T = 1.0 / sample_rate_hz
    hold = (1 - np.exp(-1j * w * T)) / (1j * w * T) * np.exp(-1j * w * T * delay_samples)
    out = np.zeros((w.size, len(ctrl.k_h), len(ctrl.k_h)), dtype=complex)
    for i, (k, wh) in enumerate(zip(ctrl.k_h, ctrl.omega_h)):
        out[:, i, i] = sampled_df(k, wh, w, sample_rate_hz) * hold
    return out


def frequency_grid(plant: Plant, points: int = 1500) -> np.ndarray:
    """Log grid for a model (denser around lightly damped poles); the data grid for FRD-only plants."""
    if plant.ss is None:
        assert plant.frd is not None
        return np.asarray(plant.frd.omega_rad_s, dtype=float)
    poles = np.linalg.eigvals(plant.ss.A)
    wn = np.abs(poles)
    wn_pos = wn[wn > 0]
    if plant.frd is not None:
        lo, hi = plant.frd.omega_rad_s[0], plant.frd.omega_rad_s[-1]
    elif wn_pos.size:
        lo, hi = wn_pos.min() / 100, wn_pos.max() * 10
    else:
        lo, hi = 1e-2, 1e4
    grid = [np.logspace(np.log10(lo), np.log10(hi), points)]
    for p, m in zip(poles, wn):
        zeta = -p.real / m if m > 0 else 1.0
        if m > 0 and p.imag > 0 and zeta < 0.2:
            grid.append(m * (1 + max(zeta, 1e-6) * np.linspace(-20, 20, 161)))
    g = np.unique(np.concatenate(grid))
    g = g[(g >= lo) & (g <= hi)]
    wd = np.abs(poles.imag[np.abs(poles.real) < 1e-12 * np.maximum(wn, 1)])
    return g[np.all(np.abs(g[:, None] - wd[None, :]) > 1e-9 * g[:, None], axis=1)] if wd.size else g


def _peak(omega: np.ndarray, mag: np.ndarray, f: Callable[[float], float] | None) -> tuple[float, float]:
    """Maximum of ``mag`` on the grid, refined by a bounded search when ``f`` can evaluate it."""
    j = int(np.argmax(mag))
    wj, mj = float(omega[j]), float(mag[j])
    if f is None or j == 0 or j == omega.size - 1:
        return wj, mj
    from scipy.optimize import minimize_scalar

    lo, hi = np.log(omega[j - 1]), np.log(omega[j + 1])
    res = minimize_scalar(lambda s: -f(float(np.exp(s))), bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-10})
    return (float(np.exp(res.x)), float(-res.fun)) if -res.fun > mj else (wj, mj)


def peak_table(omega: np.ndarray, G: np.ndarray, T: np.ndarray, names: tuple[str, ...],
               evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None) -> tuple[PeakRow, ...]:
    """Per diagonal channel: open/closed-loop peak (refined if ``evaluate(omega) -> (G, D)`` is given)."""
    rows = []
    db = lambda x: 20 * np.log10(x)  # noqa: E731
    for i, name in enumerate(names):
        fo = fc = None
        if evaluate is not None:
            fo = lambda w, i=i: float(abs(evaluate(np.array([w]))[0][0, i, i]))  # noqa: E731
            fc = lambda w, i=i: float(abs(closed_loop_response(*evaluate(np.array([w])))[0, i, i]))  # noqa: E731
        wo, mo = _peak(omega, np.abs(G[:, i, i]), fo)
        wc, mc = _peak(omega, np.abs(T[:, i, i]), fc)
        rows.append(PeakRow(name, wo / (2 * np.pi), db(mo), wc / (2 * np.pi), db(mc), db(mo) - db(mc),
                            db(abs(G[0, i, i])), db(abs(T[0, i, i]))))
    return tuple(rows)


def eigenloci_check(omega: np.ndarray, G: np.ndarray, Dh: np.ndarray, clearance: float = 0.1,
                    evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None, *,
                    winding_evaluate: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
                    ) -> EigenlociCheck:
    """``min over w of min_i |1 - lambda_i(G D)|`` (refined near the grid minimum if possible).

    Passes when that distance exceeds ``clearance`` and ``det(I - G D)`` makes no net half turn
    (``round(2 * net_turns) == 0``; doubled for negative frequencies this is the Nyquist count).
    """
    lam = np.linalg.eigvals(G @ Dh)
    turns, step = _winding(omega, np.linalg.det(np.eye(G.shape[-1])[None] - G @ Dh), winding_evaluate or evaluate)
    dist = np.abs(1 - lam)
    j = int(np.argmin(dist.min(axis=1)))
    wj, dj = float(omega[j]), float(dist[j].min())
    ev = complex(lam[j][np.argmin(dist[j])])
    if evaluate is not None and 0 < j < omega.size - 1:
        from scipy.optimize import minimize_scalar

        def d(s: float) -> float:
            g, dd = evaluate(np.array([np.exp(s)]))
            return float(np.abs(1 - np.linalg.eigvals(g[0] @ dd[0])).min())

        res = minimize_scalar(d, bounds=(np.log(omega[j - 1]), np.log(omega[j + 1])), method="bounded",
                              options={"xatol": 1e-10})
        if res.fun < dj:
            wj, dj = float(np.exp(res.x)), float(res.fun)
            g, dd = evaluate(np.array([wj]))
            lw = np.linalg.eigvals(g[0] @ dd[0])
            ev = complex(lw[np.argmin(np.abs(1 - lw))])
    verified = step <= MAX_WINDING_STEP_DEG
    return EigenlociCheck(dj, wj / (2 * np.pi), ev, clearance, turns, step,
                          bool(dj > clearance and round(2 * turns) == 0 and verified), verified)


# unwrap() counts turns correctly only if the phase moves less than half a turn between grid
# points; a quarter turn leaves a factor-2 safety margin for features between the points
MAX_WINDING_STEP_DEG = 45.0


def _winding(omega: np.ndarray, det: np.ndarray, evaluate, rounds: int = 12,
             max_points: int = 200000) -> tuple[float, float]:
    """(net turns, largest phase step in degrees) of ``det(I - G D)``, refined where steps are large."""
    w, d = np.asarray(omega, float), np.asarray(det, complex)
    for _ in range(rounds if evaluate is not None else 0):
        ph = np.unwrap(np.angle(d))
        big = np.flatnonzero(np.degrees(np.abs(np.diff(ph))) > MAX_WINDING_STEP_DEG)
        if big.size == 0 or w.size + big.size > max_points:
            break
        wm = np.sqrt(w[big] * w[big + 1])  # geometric midpoints: the grids are logarithmic
        g, dd = evaluate(wm)
        dm = np.linalg.det(np.eye(g.shape[-1])[None] - g @ dd)
        order = np.argsort(np.concatenate([w, wm]))
        w, d = np.concatenate([w, wm])[order], np.concatenate([d, dm])[order]
    phase = np.unwrap(np.angle(d))
    turns = float((phase[-1] - phase[0]) / (2 * np.pi))
    step = float(np.degrees(np.abs(np.diff(phase)).max())) if phase.size > 1 else 0.0
    return turns, step


def plant_response(plant: Plant, points: int = 1500) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """``[(source, omega, G)]``: the model on :func:`frequency_grid` and/or the FRD data."""
    from higs_cli.lti import freqresp

    out = []
    if plant.ss is not None:
        w = frequency_grid(plant, points)
        out.append(("model", w, freqresp(plant.ss, w)))
    if plant.frd is not None:
        out.append(("frd", np.asarray(plant.frd.omega_rad_s, float), np.asarray(plant.frd.response, complex)))
    return out


# ------------------------------------------------------------------ `higs freq` core
def frequency_response(plant: Plant, ctrl: Controller, *, sampled: bool = False, points: int = 1500,
                       clearance: float = 0.1) -> FreqResult:
    """Open loop, DF closed loop, peak table and eigenloci check for every data source of ``plant``."""
    from higs_cli.lti import freqresp

    impl = plant.implementation.merged(ctrl.implementation)
    fs = impl.sample_rate_hz if sampled else None
    if sampled and not fs:
        raise InputError(plant.source_file or plant.name, "implementation.sample_rate_hz",
                         "the sampled describing function needs a sample rate in the plant or controller file")
    delay = impl.delay if sampled else 0
    closed_form = ctrl.type != "cascade_higs" and not sampled
    names = plant.output_names()
    responses, omitted = [], []
    for source, w, G in plant_response(plant, points):
        if fs:
            keep = w < np.pi * fs  # the sampled DF exists below Nyquist only
            text = above_nyquist(source, w, keep, fs)
            if not keep.any():
                raise InputError(plant.source_file or plant.name, "implementation.sample_rate_hz",
                                 f"{text}, so the sampled describing function has no point to evaluate "
                                 "(use the continuous describing function, or a sample rate above twice the data's band)")
            if text:
                omitted.append(text)
            w, G = w[keep], G[keep]
        try:
            D = controller_df(ctrl, w, sample_rate_hz=fs, delay_samples=delay)
        except ArgumentError as exc:  # the sampled DF's cost bound: name the file's field, not an argument
            if exc.argument != "sample_rate_hz":
                raise
            raise InputError(plant.source_file or plant.name, "implementation.sample_rate_hz",
                             f"{source}: {exc.expected} (the continuous describing function has no such cost)") from None
        T = closed_loop_response(G, D)
        evaluate = None
        if source == "model" and closed_form:  # refine peaks and the eigenloci minimum off the grid
            def evaluate(wv: np.ndarray, ss=plant.ss) -> tuple[np.ndarray, np.ndarray]:
                return freqresp(ss, wv), controller_df(ctrl, wv)
        peaks = peak_table(w, G, T, names, evaluate)
        wind = None
        if source == "model" and not closed_form:  # sampled/cascade DF: used only to refine the winding count
            def wind(wv: np.ndarray, ss=plant.ss) -> tuple[np.ndarray, np.ndarray]:
                return freqresp(ss, wv), controller_df(ctrl, wv, sample_rate_hz=fs, delay_samples=delay)
        eig = eigenloci_check(w, G, D, clearance, evaluate, winding_evaluate=wind)
        responses.append(LoopResponse(source, w, G, D, T, peaks, eig))
    kind = ("sampled HIGS + zero-order hold" + (f" + {delay}-sample delay" if delay else "")
            + f" at {fs:g} Hz") if fs else "continuous HIGS"
    return FreqResult(plant.name, names, ctrl.to_dict(), kind, fs, tuple(responses), omitted=tuple(omitted))


def above_nyquist(source: str, omega: np.ndarray, keep: np.ndarray, fs: float) -> str:
    """Which points of ``source`` the sampled DF leaves out (``keep`` False): '' when none."""
    from higs_cli.numbers import num

    out = np.asarray(omega, float)[~np.asarray(keep, bool)] / (2 * np.pi)
    if out.size == 0:
        return ""
    span = f"{num(out.min())} Hz" if out.size == 1 else f"{num(out.min())} to {num(out.max())} Hz"
    nyq = f"the Nyquist frequency {num(fs / 2)} Hz ({num(fs)} Hz sampling)"
    if out.size == omega.size:
        return f"{source}: all {omega.size} frequency points ({span}) are at or above {nyq}"
    return (f"{source}: {out.size} of {omega.size} frequency points ({span}) are at or above {nyq} and are "
            "left out (the sampled describing function exists below it only)")


# ------------------------------------------------------------------ omega_h tuning from FRD
@dataclass(frozen=True)
class FrdTuning:
    """omega_h chosen by the DF closed-loop resonance peak (a DF argument, not a guarantee)."""

    omega_h: tuple[float, ...]
    k_h: tuple[float, ...]
    objective: str
    score_db: float
    peaks: tuple[PeakRow, ...]
    bandwidth_hz: tuple[float, ...]
    target_met: bool
    source: str
    evaluations: int
    grid_rad_s: tuple[tuple[float, ...], ...]
    note: str = DF_NOTE
    peak_reduction_db: float = float("nan")   # worst channel's open/closed-loop peak ratio on the data
    warnings: tuple[str, ...] = ()             # e.g. the optimum was on a grid edge and the grid widened
    rule: str = ""                             # how omega_h was picked from the scores

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


# omega_h enters the HIGS only through omega_h / (k_h omega) (switching angle of the describing
# function), as in the time-domain sweep: the default grid is k_h x the peak frequency x this span
FRD_GRID_SPAN = (10 ** -2.5, 10 ** 0.5)
FRD_GRID_POINTS = 31
FRD_WIDEN_STEPS = 3          # at most this many one-decade extensions when the optimum is on an edge
FRD_PEAK_TOLERANCE_DB = 1.0  # "peak": the smallest common scaling of omega_h within this of the best peak


def _bandwidth(omega: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Per channel: first frequency (Hz) where ``|T_ii|`` drops 3 dB below its low-frequency value."""
    out = []
    for i in range(T.shape[1]):
        m = np.abs(T[:, i, i])
        below = np.nonzero(m < m[0] / np.sqrt(2))[0]
        out.append(omega[below[0]] / (2 * np.pi) if below.size else omega[-1] / (2 * np.pi))
    return np.array(out)


def tune_omega_frd(plant: Plant, k_h: Any, ctrl_type: str, *, grid: Any = None, objective: str = "peak",
                   bandwidth_hz: float | None = None, points: int = 1500) -> FrdTuning:
    """Choose omega_h (one per channel) minimizing the DF closed-loop resonance peak.

    Parameters
    ----------
    plant : Plant
        Uses the FRD data if present, else the model on :func:`frequency_grid` (so it works on
        FRD-only plants, for which no NI-lemma design exists).
    k_h : sequence of float
        Gains (already chosen, e.g. by the DC condition ``K_h^-1 - G(0) > 0``).
    ctrl_type : {"higs", "multi_higs"}
    grid : array_like, optional
        Candidate omega_h in rad/s: one 1-D array for every channel, or one array per channel.
        Default: ``k_h`` times each channel's open-loop peak frequency times ``FRD_GRID_SPAN``
        (``FRD_GRID_POINTS`` log-spaced points): omega_h acts through ``omega_h / (k_h omega)``.
        When the optimum lies on an edge of the default grid, the grid is widened by a decade on
        that side (up to ``FRD_WIDEN_STEPS`` times) and ``warnings`` says so; on an edge of a
        given grid it is only warned about.
    objective : {"peak", "peak_low_gain", "bandwidth"}
        ``peak``: minimize the worst channel's closed-loop/open-loop peak ratio (dB).
        ``peak_low_gain``: the same minimum, then omega_h scaled down (all channels together) to
        the smallest value whose peak is within ``FRD_PEAK_TOLERANCE_DB`` of it (see below).
        ``bandwidth``: the same among candidates whose every channel's closed-loop -3 dB
        bandwidth is at least ``bandwidth_hz`` (``target_met`` says whether any was).

    Channels are searched jointly: the full product grid for up to two channels, coordinate
    descent above; then a coordinate refinement on a finer grid. The DF optimum is flat; with
    ``peak_low_gain`` (what ``higs design`` uses for FRD-only plants) omega_h is scaled down to the
    smallest value whose peak is within ``FRD_PEAK_TOLERANCE_DB`` of the best: the least HIGS gain
    at high frequency, where data-only design knows nothing beyond the measured band. ``peak_reduction_db`` is what
    the chosen point achieves on the data. A describing-function argument (see ``note``), not a
    guarantee.
    """
    src = plant.source_file or plant.name
    if ctrl_type not in ("higs", "multi_higs"):
        raise InputError(src, "controller.type", f"omega_h tuning from FRD supports higs and multi_higs, got {ctrl_type}")
    if objective not in ("peak", "bandwidth", "peak_low_gain"):
        raise InputError("options", "objective", f"expected 'peak', 'peak_low_gain' or 'bandwidth', got {objective!r}")
    if objective == "bandwidth" and not (bandwidth_hz and bandwidth_hz > 0):
        raise InputError("options", "bandwidth_hz", "objective 'bandwidth' needs a target > 0 Hz")
    k = tuple(float(v) for v in np.atleast_1d(k_h))
    source, w, G = plant_response(plant, points)[-1]  # FRD if present (listed last), else the model
    c = G.shape[1]
    if G.shape[1] != G.shape[2] or len(k) != c or (ctrl_type == "higs" and c != 1):
        raise InputError(src, "controller.k_h", f"expected {c} gain(s) for a {G.shape[1]}x{G.shape[2]} plant, got {len(k)}")
    ol_peak = np.array([np.abs(G[:, i, i]).max() for i in range(c)])
    w_res = np.array([w[np.argmax(np.abs(G[:, i, i]))] for i in range(c)])
    if grid is None:
        cands = [k[i] * w_res[i] * np.geomspace(*FRD_GRID_SPAN, FRD_GRID_POINTS) for i in range(c)]
    else:
        items = list(grid)
        if len(items) == c and all(np.ndim(x) == 1 for x in items):
            cands = [np.asarray(x, float) for x in items]
        else:
            cands = [np.asarray(items, float).ravel()] * c
        if any(g.size == 0 or np.any(~np.isfinite(g)) or np.any(g <= 0) for g in cands):
            raise InputError("options", "grid", "expected positive finite omega_h candidates (rad/s)")
    from higs_cli.freq.element import multi_df

    count = 0
    cache: dict[tuple[float, ...], tuple[float, np.ndarray]] = {}

    def score(wh: tuple[float, ...]) -> float:
        nonlocal count
        if wh not in cache:
            count += 1
            T = closed_loop_response(G, multi_df(k, wh, w))
            ratio = max(20 * np.log10(np.abs(T[:, i, i]).max() / ol_peak[i]) for i in range(c))
            bw = _bandwidth(w, T)
            if objective == "bandwidth" and bw.min() < bandwidth_hz:
                ratio = 1e3 + 1e3 * (bandwidth_hz - bw.min()) / bandwidth_hz  # infeasible: rank by shortfall
            cache[wh] = (float(ratio), bw)
        return cache[wh][0]

    warnings: list[str] = []
    best = _search(cands, score)
    for _ in range(FRD_WIDEN_STEPS if grid is None else 0):
        edges = _on_edge(best, cands)
        if not edges:
            break
        for i, side in edges:
            g = np.sort(cands[i])
            step = np.log(g[1] / g[0]) if g.size > 1 else np.log(10.0)
            more = np.exp(np.log(g[0 if side < 0 else -1]) + side * step * np.arange(1, int(np.ceil(np.log(10) / step)) + 1))
            cands[i] = np.sort(np.concatenate([g, more]))
            warnings.append(f"channel {i + 1}: the best omega_h ({best[i]:.4g} rad/s) was on the "
                            f"{'lower' if side < 0 else 'upper'} edge of the grid; grid widened by a decade")
        best = _search(cands, score)
    for i, side in _on_edge(best, cands):
        warnings.append(f"channel {i + 1}: the best omega_h ({best[i]:.4g} rad/s) is on the "
                        f"{'lower' if side < 0 else 'upper'} edge of the grid: the optimum may lie outside it")
    best = _refine(best, cands, score)
    rule = "minimum of the worst channel's DF closed-loop/open-loop peak ratio"
    if objective == "peak_low_gain":
        top, chosen = score(best), best
        for f in np.geomspace(1.0, 0.1, 41)[1:]:
            cand = tuple(float(v * f) for v in best)
            if score(cand) > top + FRD_PEAK_TOLERANCE_DB:
                break
            chosen = cand
        best = chosen
        rule = (f"the smallest common scaling of the DF optimum whose worst peak ratio is within "
                f"{FRD_PEAK_TOLERANCE_DB:g} dB of the best ({top:.2f} dB): the DF optimum is flat, and a "
                "lower omega_h means less HIGS gain at high frequency, where the data end")
    score(best)
    bw = cache[best][1]
    T = closed_loop_response(G, multi_df(k, best, w))
    peaks = peak_table(w, G, T, plant.output_names()[:c])
    met = objective != "bandwidth" or bool(bw.min() >= bandwidth_hz)
    worst = float(max(r.closed_loop_peak_db - r.open_loop_peak_db for r in peaks))
    return FrdTuning(best, k, objective, worst, peaks, tuple(float(b) for b in bw), met, source, count,
                     tuple(tuple(float(v) for v in g) for g in cands), peak_reduction_db=-worst,
                     warnings=tuple(warnings), rule=rule)


def _search(cands: list[np.ndarray], score: Callable[[tuple[float, ...]], float]) -> tuple[float, ...]:
    """Best grid point: the full product grid for up to two channels, coordinate descent above."""
    c = len(cands)
    if c <= 2:
        import itertools

        return min(itertools.product(*[tuple(map(float, g)) for g in cands]), key=score)
    best = tuple(float(g[np.argmin(np.abs(np.log(g / np.sqrt(g[0] * g[-1]))))]) for g in cands)
    for _ in range(3):
        for i in range(c):
            best = min((best[:i] + (float(v),) + best[i + 1:] for v in cands[i]), key=score)
    return best


def _on_edge(best: tuple[float, ...], cands: list[np.ndarray]) -> list[tuple[int, int]]:
    """(channel, -1 lower / +1 upper) for every channel whose best value is a grid end."""
    out = []
    for i, g in enumerate(cands):
        if g.size > 2 and best[i] <= float(np.min(g)):
            out.append((i, -1))
        elif g.size > 2 and best[i] >= float(np.max(g)):
            out.append((i, 1))
    return out


def _refine(best: tuple[float, ...], cands: list[np.ndarray], score: Callable) -> tuple[float, ...]:
    """Coordinate refinement between neighbouring grid values."""
    for _ in range(2):
        for i in range(len(cands)):
            g = np.sort(cands[i])
            step = np.log(g[1] / g[0]) if g.size > 1 else np.log(1.2)
            fine = best[i] * np.exp(np.linspace(-step, step, 9))
            best = min((best[:i] + (float(v),) + best[i + 1:] for v in fine), key=score)
    return best
