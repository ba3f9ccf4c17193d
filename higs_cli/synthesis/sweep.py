"""omega_h (and the gain scaling) by a simulated sweep: coarse grid, then local refinement.

The core takes a ``simulate_batch(k_h (N, c), omega_h (N, c)) -> result`` callable whose result has
the arrays of :class:`higs_cli.sim.batch.SweepResult` (``settling_time_s``, ``overshoot_pct``,
``iae``, ``diverged``, ``settled``); production passes ``higs_cli.sim.batch.sweep`` bound to the
plant, scenario and implementation, tests may pass a cheap scoring function.

MIMO channels are tuned jointly (every run closes all loops): a full product grid for up to two
channels, a common ratio to each channel's resonance plus per-channel refinement lines beyond.
"""

from __future__ import annotations

import itertools
import math
from typing import Any, Callable

import numpy as np

from higs_cli.synthesis.result import SweepOutcome

METRICS = ("settling", "overshoot", "iae", "mix")
MAX_FULL_GRID = 4000       # runs of the coarse stage before switching to the common-ratio grid
# runs per batch call (progress granularity). Below the batch kernel's wide-lane threshold (4 x 32 runs)
# and a multiple of its narrow width (8): every call of a design runs the same lane width, so a first
# design after install compiles one sweep kernel, not two (the results do not depend on the width)
CHUNK = 120

Progress = Callable[[int, int, str], None]


def _aggregate(res: Any) -> dict[str, np.ndarray]:
    """Per run: worst settling time / overshoot over the outputs, total IAE."""
    st = np.asarray(res.settling_time_s, float)
    os_ = np.asarray(res.overshoot_pct, float)
    ia = np.asarray(res.iae, float)
    return {"settling": np.max(st, axis=1), "overshoot": np.max(os_, axis=1), "iae": np.sum(ia, axis=1),
            "settling_all": st, "overshoot_all": os_, "iae_all": ia,
            "diverged": np.asarray(res.diverged, bool),
            "settled": np.all(np.asarray(res.settled, bool), axis=1)}


def score_runs(agg: dict[str, np.ndarray], metric: str, weights: tuple[float, float, float],
               open_loop: dict[str, float], max_overshoot: float | None) -> tuple[np.ndarray, list[str]]:
    """Scores (lower is better; NaN where rejected) and the rejection reason of each run."""
    n = agg["settling"].size
    reasons = [""] * n
    for i in range(n):
        if agg["diverged"][i] or not np.isfinite(agg["iae"][i]):
            reasons[i] = "diverged"
        elif not agg["settled"][i]:
            reasons[i] = "unsettled"
        elif max_overshoot is not None and agg["overshoot"][i] > max_overshoot:
            reasons[i] = f"overshoot > {max_overshoot:g} %"
    if metric == "mix":
        def norm(key: str) -> np.ndarray:
            ref = open_loop.get(key, 0.0)
            return agg[key] / ref if ref and math.isfinite(ref) and ref > 0 else agg[key]
        s = weights[0] * norm("settling") + weights[1] * norm("overshoot") + weights[2] * norm("iae")
    else:
        s = agg[metric].astype(float).copy()
    s = np.where([r == "" for r in reasons], s, np.nan)
    return s, reasons


def best_index(scores: np.ndarray, iae: np.ndarray) -> int | None:
    """Lowest score; ties (settling times are whole samples) go to the lower IAE."""
    ok = np.flatnonzero(np.isfinite(scores))
    if ok.size == 0:
        return None
    order = np.lexsort((iae[ok], scores[ok]))
    return int(ok[order[0]])


def _admissible(ctrl_type: str, k: np.ndarray, w: np.ndarray) -> bool:
    # cascade NNI: k2 omega1 <= k1 omega2
    return ctrl_type != "cascade_higs" or k[1] * w[0] <= k[0] * w[1] * (1 + 1e-12)


class _Runner:
    """Evaluates points in chunks, remembers everything, skips points already run."""

    def __init__(self, ctrl_type: str, gains_for: Callable[[float], np.ndarray],
                 simulate_batch: Callable[[np.ndarray, np.ndarray], Any], progress: Progress | None):
        self.ctrl_type, self.gains_for, self.sim, self.progress = ctrl_type, gains_for, simulate_batch, progress
        self.rows: list[tuple[float, np.ndarray, np.ndarray, int]] = []   # (fraction, k, w, stage)
        self.aggs: list[dict[str, np.ndarray]] = []
        self.seen: set[tuple] = set()

    def run(self, points: list[tuple[float, np.ndarray]], stage: int, label: str) -> None:
        todo = []
        for f, w in points:
            k = self.gains_for(f)
            key = (round(f, 12),) + tuple(np.round(np.log(np.maximum(w, 1e-300)), 10))
            if key in self.seen or not _admissible(self.ctrl_type, k, w):
                continue
            self.seen.add(key)
            todo.append((f, k, w))
        total = len(todo)
        for s in range(0, total, CHUNK):
            part = todo[s:s + CHUNK]
            K = np.array([p[1] for p in part], float)
            W = np.array([p[2] for p in part], float)
            self.aggs.append(_aggregate(self.sim(K, W)))
            self.rows += [(f, k, w, stage) for f, k, w in part]
            if self.progress is not None:
                self.progress(min(s + CHUNK, total), total, label)

    def merged(self) -> dict[str, np.ndarray]:
        return {key: np.concatenate([a[key] for a in self.aggs]) for key in self.aggs[0]}


def coarse_points(grid: list[np.ndarray], fractions: tuple[float, ...]) -> tuple[list, str]:
    """Full product grid (c <= 2 or small), else the 'diagonal' common-ratio grid."""
    c = len(grid)
    size = len(fractions) * math.prod(len(g) for g in grid)
    if c <= 2 or size <= MAX_FULL_GRID:
        pts = [(f, np.array(w)) for f in fractions for w in itertools.product(*grid)]
        return pts, "product"
    n = min(len(g) for g in grid)
    pts = [(f, np.array([g[j] for g in grid])) for f in fractions for j in range(n)]
    return pts, "common-ratio"


def _log_steps(grid: list[np.ndarray], w: np.ndarray) -> np.ndarray:
    """Local log spacing of each channel's grid at ``w`` (largest gap to a neighbour)."""
    h = np.empty(len(grid))
    for i, g in enumerate(grid):
        lg = np.log(np.sort(np.asarray(g, float)))
        h[i] = float(np.max(np.diff(lg))) if lg.size > 1 else math.log(1.25)
        j = int(np.argmin(np.abs(lg - math.log(w[i]))))
        gaps = [lg[j] - lg[j - 1]] if j > 0 else []
        gaps += [lg[j + 1] - lg[j]] if j + 1 < lg.size else []
        if gaps:
            h[i] = max(gaps)
    return h


def refine_points(best_w: np.ndarray, best_f: float, h: np.ndarray, df: float,
                  fractions: tuple[float, ...]) -> list[tuple[float, np.ndarray]]:
    """Points within one step ``h`` (log) of the best, at half steps; fractions within ``df``/2."""
    offs = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
    fr = [best_f] if len(fractions) == 1 else sorted({f for f in (best_f - df / 2, best_f, best_f + df / 2)
                                                      if 0.0 < f <= 1.0})
    c = best_w.size
    pts = []
    if c <= 2:
        for f in fr:
            for o in itertools.product(offs, repeat=c):
                pts.append((f, best_w * np.exp(np.array(o) * h)))
    else:
        for f in fr:
            pts.append((f, best_w.copy()))
            for i in range(c):
                for o in offs:
                    w = best_w.copy()
                    w[i] *= math.exp(o * h[i])
                    pts.append((f, w))
    return pts


ROBUST_RADII = (0.02, 0.05)   # relative omega_h perturbations checked around the chosen point
ROBUST_K_RADIUS = 0.10        # relative k_h perturbation checked around the chosen point
ROBUST_FACTOR = 1.25          # warn when a +-5 % omega_h or +-10 % k_h move worsens the score by more


def _robustness(runner: _Runner, best: int, metric: str, weights: tuple[float, float, float],
                ol_ref: dict[str, float], max_overshoot: float | None) -> dict[str, Any]:
    """Worst score when every omega_h moves by +-r (all sign combinations up to two channels,
    one channel at a time beyond), and when k_h moves by +-10 %: a choice on a narrow spike of a
    jagged landscape shows here. All perturbed runs go to the batch in one call (one kernel launch)."""
    f, k, w, _ = runner.rows[best]
    c = w.size
    groups: list[tuple[str, str, float, np.ndarray, np.ndarray]] = []   # (key, parameter, radius, K, W)
    for r in ROBUST_RADII:
        dirs = [np.array(d) for d in itertools.product((-1.0, 0.0, 1.0), repeat=c) if any(d)] if c <= 2 else \
            [s * np.eye(c)[i] for i in range(c) for s in (-1.0, 1.0)]
        W = np.array([w * (1.0 + r * d) for d in dirs])
        keep = [i for i in range(len(W)) if _admissible(runner.ctrl_type, k, W[i])]
        if keep:
            groups.append((f"{r:g}", "omega_h", r, np.repeat(k[None, :], len(keep), axis=0), W[keep]))
    # the gains too: a k_h that is 10 % off (a drifting actuator gain, a rounded controller file)
    r = ROBUST_K_RADIUS
    dirs = [np.array(d) for d in itertools.product((-1.0, 0.0, 1.0), repeat=c) if any(d)] if c <= 2 else \
        [s * np.ones(c) for s in (-1.0, 1.0)]
    K = np.array([k * (1.0 + r * d) for d in dirs])
    keep = [i for i in range(len(K)) if _admissible(runner.ctrl_type, K[i], w)]
    if keep:
        groups.append((f"k_h {r:g}", "k_h", r, K[keep], np.repeat(w[None, :], len(keep), axis=0)))
    if not groups:
        return {}
    agg = _aggregate(runner.sim(np.concatenate([g[3] for g in groups]), np.concatenate([g[4] for g in groups])))
    out: dict[str, Any] = {}
    start = 0
    for key, par, r, Kg, _ in groups:
        part = {name: v[start:start + len(Kg)] for name, v in agg.items()}
        start += len(Kg)
        sc, rs = score_runs(part, metric, weights, ol_ref, max_overshoot)
        out[key] = {"runs": len(Kg), "worst_score": float(np.nanmax(sc)) if np.any(np.isfinite(sc)) else None,
                    "rejected": int(sum(1 for x in rs if x)), "parameter": par, "radius": r}
    return out


def robustness_warning(chosen_score: float, robustness: dict[str, Any], metric: str,
                       factor: float = ROBUST_FACTOR) -> str | None:
    """A warning when the chosen point sits on a narrow ridge, else None.

    Checked: omega_h moved by +-5 % and k_h by +-10 % (the entries of :func:`_robustness`); a ridge
    is a worst score above ``factor`` times the chosen one, or any rejected (unsettled, diverged) run.
    """
    bad = []
    for v in robustness.values():
        par, r = v.get("parameter", "omega_h"), float(v.get("radius", 0.0))
        if par == "omega_h" and r < 0.05 - 1e-12:
            continue
        worst = v.get("worst_score")
        ratio = None if worst is None or not chosen_score > 0 else worst / chosen_score
        if v.get("rejected") or ratio is None or ratio > factor:
            what = f"+-{r * 100:g} % {par}"
            if v.get("rejected"):
                bad.append(f"{what}: {v['rejected']} of {v['runs']} runs rejected (unsettled or diverged)")
            elif ratio is not None:
                bad.append(f"{what}: {metric} {ratio:.2f}x the chosen value")
    if not bad:
        return None
    return (f"narrow optimum: the chosen point degrades by more than {factor:g}x under small changes ("
            + "; ".join(bad) + "); expect a device to perform worse than the chosen score, consider a "
            "smoother metric or a point with more margin")


def run_sweep(*, ctrl_type: str, gains_for: Callable[[float], np.ndarray], grid: list[np.ndarray],
              fractions: tuple[float, ...], metric: str, weights: tuple[float, float, float],
              max_overshoot: float | None, refine_rounds: int,
              simulate_batch: Callable[[np.ndarray, np.ndarray], Any],
              open_loop: dict[str, Any], progress: Progress | None = None,
              context: dict[str, Any] | None = None) -> SweepOutcome:
    """Coarse grid x gain fractions, then ``refine_rounds`` rounds around the best point.

    ``open_loop`` holds the open-loop metrics per output (``settling_time_s``, ``overshoot_pct``,
    ``iae``): the normalization of the ``mix`` metric and the report's baseline.
    Returns a :class:`SweepOutcome`; ``chosen is None`` when no point was accepted (the caller
    turns that into a negative result with the rejection counts).
    """
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {METRICS}")
    runner = _Runner(ctrl_type, gains_for, simulate_batch, progress)
    ol_st = np.asarray(open_loop["settling_time_s"], float)
    ol_os = np.asarray(open_loop["overshoot_pct"], float)
    ol_ia = np.asarray(open_loop["iae"], float)
    ol_ref = {"settling": float(np.max(ol_st)), "overshoot": float(np.max(ol_os)), "iae": float(np.sum(ol_ia))}
    pts, layout = coarse_points(grid, fractions)
    runner.run(pts, 0, "coarse grid")
    fr_sorted = sorted(fractions)
    df = float(np.min(np.diff(fr_sorted))) if len(fr_sorted) > 1 else 0.0
    best = None
    for rnd in range(1, refine_rounds + 1):
        agg = runner.merged()
        scores, _ = score_runs(agg, metric, weights, ol_ref, max_overshoot)
        best = best_index(scores, agg["iae"])
        if best is None:
            break
        f_b, _, w_b, _ = runner.rows[best]
        h = _log_steps(grid, w_b) / (2 ** (rnd - 1))
        runner.run(refine_points(w_b, f_b, h, df / (2 ** (rnd - 1)), fractions), rnd, f"refine {rnd}")
    agg = runner.merged()
    scores, reasons = score_runs(agg, metric, weights, ol_ref, max_overshoot)
    best = best_index(scores, agg["iae"])
    robustness = {} if best is None else _robustness(runner, best, metric, weights, ol_ref, max_overshoot)
    return SweepOutcome(
        method="time_domain", metric=metric, weights=tuple(weights), max_overshoot=max_overshoot,
        layout=layout, grid=tuple(tuple(float(v) for v in g) for g in grid),
        gain_fractions=tuple(float(f) for f in fractions),
        fraction=np.array([r[0] for r in runner.rows]), k_h=np.array([r[1] for r in runner.rows]),
        omega_h=np.array([r[2] for r in runner.rows]), stage=np.array([r[3] for r in runner.rows]),
        settling_time_s=agg["settling_all"], overshoot_pct=agg["overshoot_all"], iae=agg["iae_all"],
        scores=scores, reasons=tuple(reasons), chosen=best,
        open_loop=dict(open_loop),
        context=dict(context or {}), robustness=robustness)
