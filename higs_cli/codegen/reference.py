"""The generated controller's arithmetic in Python, for either precision.

Used to measure what single precision changes on the harness scenario before any C compiler
runs (``higs codegen --real float`` reports it). numpy ``float32`` scalars round every operation
to binary32 as C does with ``FLT_EVAL_METHOD == 0``; the plant runs in double as in the harness.
"""

from __future__ import annotations

import numpy as np

from higs_cli.codegen.spec import ControllerSpec, LoopSpec


def _proj(cand, b, zero):
    lo = b if b < zero else zero
    hi = b if b > zero else zero
    if cand > hi:
        return hi
    if cand < lo:
        return lo
    return cand


def run_controller(spec: ControllerSpec, e: np.ndarray) -> np.ndarray:
    """Controller outputs for the input sequence ``e`` (samples x channels), in ``spec.real``."""
    R = np.float32 if spec.real == "float" else np.float64
    step = _stepper(spec, R)
    return np.array([step(row) for row in e], dtype=R).reshape(e.shape[0], spec.n_channels)


def _update(spec, xh, ep, ek, kh, tom, zero):
    if spec.type == "cascade_higs":
        v1 = _proj(xh[0] + tom[0] * ep[0], kh[0] * ek[0], zero)
        v2 = _proj(xh[1] + tom[1] * xh[0], kh[1] * v1, zero)
        return [v1, v2]
    return [_proj(xh[i] + tom[i] * ep[i], kh[i] * ek[i], zero) for i in range(len(xh))]


def _sat(x, lim):
    t = -lim if -lim > x else x
    return lim if lim < t else t


def run_loop(spec: ControllerSpec, loop: LoopSpec) -> tuple[np.ndarray, np.ndarray]:
    """Closed loop of the harness: (y, u), one row per sample (plant in double, numpy products)."""
    R = np.float32 if spec.real == "float" else np.float64
    w = loop.w()
    N, m = w.shape
    x = np.zeros(loop.Ad.shape[0])
    Y = np.empty((N, loop.C.shape[0]))
    U = np.empty((N, m))
    step = _stepper(spec, R)
    y = loop.C @ x
    for k in range(N):
        uc = step(y[:spec.n_channels])
        u = w[k] + uc.astype(float)
        Y[k], U[k] = y, u
        x = loop.Ad @ x + loop.Bd @ u
        y = loop.C @ x
        if not np.all(np.abs(y) <= 1e300):
            return Y[:k + 1], U[:k + 1]
    return Y, U


def _stepper(spec: ControllerSpec, R):
    zero = R(0.0)
    kh = [R(v) for v in spec.k_h]
    tom = [R(v) for v in spec.tom]
    lim = None if spec.output_limit is None else [R(v) for v in spec.output_limit]
    d = spec.delay_samples
    st = {"k": 0, "xh": [zero] * spec.n_states, "ep": None, "line": [[zero] * spec.n_channels for _ in range(d + 1)]}

    def step(e):
        ek = [R(v) for v in e]
        k = st["k"]
        if k:
            st["xh"] = _update(spec, st["xh"], st["ep"], ek, kh, tom, zero)
        st["ep"] = ek
        xh = st["xh"]
        src = [xh[1]] if spec.type == "cascade_higs" else xh
        st["line"][k % (d + 1)] = [_sat(v, lim[i]) if lim else v for i, v in enumerate(src)]
        st["k"] = k + 1
        return np.array(st["line"][(k + 1) % (d + 1)], dtype=R)

    return step


def float_deviation(spec: ControllerSpec, loop: LoopSpec) -> dict:
    """How far the single-precision build moves y from the double build on the harness scenario.

    Returns ``max_abs`` (max over samples and outputs of |y_float - y_double|), ``y_scale``
    (max |y_double|) and ``relative`` = max_abs / y_scale.
    """
    from dataclasses import replace

    yd, _ = run_loop(replace(spec, real="double"), loop)
    yf, _ = run_loop(replace(spec, real="float"), loop)
    n = min(len(yd), len(yf))
    dev = float(np.max(np.abs(yf[:n] - yd[:n]), initial=0.0))
    scale = float(np.max(np.abs(yd), initial=0.0))
    return {"max_abs": dev, "y_scale": scale, "relative": dev / scale if scale > 0 else 0.0,
            "samples": int(n), "complete": len(yd) == len(yf) == loop.n_samples}
