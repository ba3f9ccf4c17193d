"""Time-domain metrics of a run, per output (peak, overshoot, settling, rise time, IAE, final value).

Definitions (the sweep kernel :func:`higs_cli.sim.kernels.sweep_chunk` uses the same ones):

- *segments*: for piecewise-constant scenarios (pulse, step) the sampled input ``w`` splits the run
  into segments at every sample where it changes (an *edge*); the run starts in segment 0 from rest.
- *settled level* ``L`` of a segment: given (``levels``, e.g. the DC steady state of the loop in
  gain mode, which the engine passes) or, without it, the output at the segment's last sample.
- *step* of an edge: ``L_new - L_old`` (``L_old = 0`` before the first segment); edges whose step
  is below 1e-9 of the largest level are not measured.
- *settling time* (2 %): from the edge to the first sample after which ``|y - L_new| <= 0.02 |step|``
  until the next edge; the worst edge is reported. ``settled`` is False when some segment ends
  outside its band (then the settling time is a lower bound).
- *overshoot %*: ``max(0, sign(step) (y - L_new)) / |step| * 100`` over the segment, worst edge.
- *rise time*: 10 % to 90 % of the step, worst edge (None if a segment never reaches 90 %).
- *IAE*: ``sum |y_k - L(k)| T`` (rectangle rule; the transient error, L = 0 without edges).
- ``initial`` scenario: one segment with level 0 and step = peak |y|.
- a pulse run that ends inside a segment (shorter than its half-period) does not measure it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from higs_cli.sim.scenarios import Scenario


@dataclass(frozen=True)
class OutputMetrics:
    output: str
    peak: float
    overshoot_pct: float | None
    settling_time_s: float | None
    rise_time_s: float | None
    iae: float
    final_value: float
    settled: bool | None = None
    edges: int = 0
    worst_edge_s: float | None = None  # time of the edge whose settling is the worst (plots zoom there)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def segment_starts(w: np.ndarray, scenario: Scenario) -> np.ndarray:
    """Start indices of the segments plus ``len(w)`` at the end."""
    N = w.shape[0]
    if scenario.kind in ("pulse", "step") and N > 1:
        ch = np.flatnonzero(np.any(w[1:] != w[:-1], axis=1)) + 1
        starts = np.concatenate([[0], ch])
    else:
        starts = np.array([0])
    return np.concatenate([starts, [N]]).astype(np.int64)


def segment_inputs(w: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """The (constant) input of each segment, shape (S, m)."""
    return w[seg[:-1]]


def truncated_last(seg: np.ndarray, w: np.ndarray, scenario: Scenario, T: float) -> bool:
    """True when a pulse run ends before its last segment is complete (that one is not measured)."""
    if scenario.kind != "pulse" or seg.size < 3 or T <= 0:
        return False
    period = 1.0 / scenario.frequency_hz
    on = bool(np.any(w[seg[-2]] != 0))
    full = (scenario.duty if on else 1.0 - scenario.duty) * period
    return (seg[-1] - seg[-2]) < int(np.floor(full / T * (1 - 1e-9)))


def edge_arrays(levels: np.ndarray, scenario: Scenario, peak: np.ndarray | None = None,
                skip_last: bool = False):
    """Per segment and output: (band, sgn) as the batch kernel takes them.

    ``band = 0.02 |step|`` or -1 when the segment's settling is not measured; ``sgn =
    sign(step) * 100 / |step|`` or 0. ``skip_last``: do not measure the last segment.
    """
    S, p = levels.shape
    if scenario.kind == "initial":
        step = np.asarray(peak, float)[None, :] if peak is not None else np.zeros((1, p))
    elif scenario.kind in ("pulse", "step"):
        prev = np.vstack([np.zeros((1, p)), levels[:-1]])
        step = levels - prev
    else:
        return -np.ones((S, p)), np.zeros((S, p))
    tol = 1e-9 * max(float(np.max(np.abs(levels), initial=0.0)), float(np.max(np.abs(step), initial=0.0)))
    big = np.abs(step) > max(tol, 1e-300)
    band = np.where(big, 0.02 * np.abs(step), -1.0)
    sgn = np.where(big, np.sign(step) * 100.0 / np.where(big, np.abs(step), 1.0), 0.0)
    if scenario.kind == "initial":
        sgn = np.zeros_like(sgn)
    if skip_last:
        band[-1] = -1.0
        sgn[-1] = 0.0
    return band, sgn


def output_metrics(t: np.ndarray, y: np.ndarray, w: np.ndarray, scenario: Scenario, *,
                   levels: np.ndarray | None = None, names: tuple[str, ...] | None = None) -> list[OutputMetrics]:
    """Metrics of each output column of ``y`` (see the module docstring for definitions)."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    N, p = y.shape
    T = float(t[1] - t[0]) if N > 1 else 0.0
    seg = segment_starts(w, scenario)
    S = seg.size - 1
    if scenario.kind == "initial" or scenario.kind not in ("pulse", "step"):
        lev = np.zeros((S, p))
    elif levels is not None:
        lev = np.asarray(levels, float).reshape(S, p)
    else:
        lev = y[seg[1:] - 1]
    peak = np.max(np.abs(y), axis=0) if N else np.zeros(p)
    band, sgn = edge_arrays(lev, scenario, peak, truncated_last(seg, w, scenario, T))
    prev = np.vstack([np.zeros((1, p)), lev[:-1]])
    out = []
    for i in range(p):
        names_i = names[i] if names is not None and i < len(names) else f"y{i + 1}"
        iae = 0.0
        worst_st, worst_ov, worst_rt = None, None, None
        worst_edge = None
        settled = True
        rise_ok = True
        n_edges = 0
        for s in range(S):
            k0, k1 = seg[s], seg[s + 1]
            ys = y[k0:k1, i]
            dev = ys - lev[s, i]
            iae += float(np.sum(np.abs(dev)) * T)
            if band[s, i] < 0:
                continue
            n_edges += 1
            outside = np.flatnonzero(np.abs(dev) > band[s, i])
            last = outside[-1] if outside.size else -1
            st = float((last + 1) * T)
            if last >= k1 - k0 - 1:
                settled = False
            if worst_st is None or st > worst_st:
                worst_st, worst_edge = st, float(t[k0])
            if scenario.kind == "initial":
                continue
            ov = max(0.0, float(np.max(sgn[s, i] * dev)))
            worst_ov = ov if worst_ov is None else max(worst_ov, ov)
            step = lev[s, i] - prev[s, i]
            frac = (ys - prev[s, i]) / step
            i10 = np.flatnonzero(frac >= 0.1)
            i90 = np.flatnonzero(frac >= 0.9)
            if i10.size and i90.size:
                rt = float((i90[0] - i10[0]) * T)
                worst_rt = rt if worst_rt is None else max(worst_rt, rt)
            else:
                rise_ok = False
        if not rise_ok:
            worst_rt = None
        out.append(OutputMetrics(
            output=names_i, peak=float(peak[i]), overshoot_pct=worst_ov,
            settling_time_s=worst_st, rise_time_s=worst_rt, iae=iae,
            final_value=float(y[-1, i]) if N else 0.0,
            settled=(settled if n_edges else None), edges=n_edges, worst_edge_s=worst_edge))
    return out


def closed_loop_dc(G0: np.ndarray, ctrl_type: str, k_h) -> np.ndarray:
    """DC gain w -> y of the loop at rest in gain mode: ``(I - G0 K)^-1 G0`` (cascade: K = k1 k2)."""
    k = np.asarray(k_h, float)
    if ctrl_type == "cascade_higs":
        K = np.array([[k[0] * k[1]]])
    else:
        K = np.diag(k)
    return np.linalg.solve(np.eye(G0.shape[0]) - G0 @ K, G0)


def dc_gain_change(G0: np.ndarray, ctrl_type: str, k_h) -> dict[str, Any]:
    """Closed- vs open-loop DC gain: matrices, per-channel ratio and the factors 1/(1 - lambda(G0 K))."""
    Gcl = closed_loop_dc(G0, ctrl_type, k_h)
    k = np.asarray(k_h, float)
    K = np.array([[k[0] * k[1]]]) if ctrl_type == "cascade_higs" else np.diag(k)
    lam = np.linalg.eigvals(G0 @ K)
    diag0 = np.diag(G0)
    ratio = np.where(np.abs(diag0) > 0, np.diag(Gcl) / np.where(np.abs(diag0) > 0, diag0, 1.0), np.nan)
    return {"open_loop": G0, "closed_loop": Gcl, "diagonal_ratio": ratio,
            "factors": np.sort(np.real(1.0 / (1.0 - lam)))}
