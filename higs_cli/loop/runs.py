"""The loop certificate's W along a simulated run: does it ever increase beyond round-off?"""

from __future__ import annotations

from typing import Any

import numpy as np

from higs_cli.loop.storage import REL_ROUNDOFF


def continuous_dW_dt(cert, A: np.ndarray, B: np.ndarray, omega_h: np.ndarray, x: np.ndarray, h: np.ndarray,
                     mode: np.ndarray | None, w: np.ndarray | None = None) -> np.ndarray:
    """dW/dt at each output sample of an exact continuous run, from the mode of each HIGS:
    integrator mode du/dt = omega_h e, gain mode du/dt = k_h de/dt (e = C x)."""
    st = cert.storage
    P, C, k, nu = st.P, st.C, st.k_h, st.nu
    u = h + (w if w is not None else 0.0)
    xd = x @ A.T + u @ B.T
    e, ed = x @ C.T, xd @ C.T
    hd = np.where(mode == 1, k * ed, omega_h * e) if mode is not None else omega_h * e
    return (2 * np.einsum("ki,ij,kj->k", x, P, xd) - np.sum(h * nu * ed, axis=1) - np.sum(hd * nu * e, axis=1)
            + np.sum(nu / k * h * hd, axis=1))


def check_run(cert, traj, *, ss=None, omega_h=None, input_free: bool = True) -> dict[str, Any]:
    """max W(k+1) - W(k) over the run (and max dW/dt for the continuous engine), flagged when an
    increase exceeds the round-off level of W's terms. Input-driven runs are reported, not flagged
    (a disturbance may feed energy in)."""
    st = cert.storage
    if st is None:
        return {"applicable": False, "reason": "no certificate (the loop is not certified)"}
    if st.engine != traj.engine:
        return {"applicable": False, "reason": f"the certificate is for the {st.engine} loop, the run is {traj.engine}"}
    out = st.increments(traj.x, traj.x_h)
    out["applicable"] = True
    out["engine"] = st.engine
    if st.engine == "continuous" and ss is not None and omega_h is not None:
        dW = continuous_dW_dt(cert, ss.A, ss.B, np.asarray(omega_h, float), traj.x, traj.x_h, traj.mode, traj.w)
        _W, size = st.values(traj.x, traj.x_h)
        out["max_dW_dt"] = float(np.max(dW))
        out["dW_dt_roundoff"] = float(REL_ROUNDOFF * np.max(size) * np.linalg.norm(ss.A, 2))
        out["flagged"] = bool(out["flagged"] or out["max_dW_dt"] > out["dW_dt_roundoff"])
    if not input_free:
        out["flagged"] = False
        out["note"] = "input-driven run: W may rise while the input feeds energy in (reported, not flagged)"
    return out


def run_note(cert, traj, *, ss=None, omega_h=None, input_free: bool = True) -> str:
    """The simulation note on the certificate's W along ``traj`` (:func:`check_run`, in words)."""
    lw = check_run(cert, traj, ss=ss, omega_h=omega_h, input_free=input_free)
    if not lw.get("applicable"):
        return f"loop certificate W not evaluated: {lw['reason']}"
    txt = (f"loop certificate W ({lw['engine']}): max W(k+1) - W(k) = {lw['max_increase']:.3g} "
           f"(round-off {lw['roundoff']:.2g})")
    if "max_dW_dt" in lw:
        txt += f", max dW/dt = {lw['max_dW_dt']:.3g} (round-off {lw['dW_dt_roundoff']:.2g})"
    return (("W INCREASED beyond round-off: " if lw["flagged"] else "") + txt
            + (f"; {lw['note']}" if "note" in lw else ""))

