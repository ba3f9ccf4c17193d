"""The sampled-loop certificate: the loop the device runs, with its delay, decided by two LMIs.

Sample period T, exact ZOH plant x_{k+1} = Ad x_k + Bd u_k, e_k = C x_k, computation delay d
(u_k = h_{k-d}), integrate-then-project HIGS h_{k+1} = clip(h_k + T omega_h e_k, between 0 and
k_h e_{k+1}). State z_k = (x_k, h_k, h_{k-1}, ..., h_{k-d}); one step is linear in
xi = (z_k, h_{k+1}): z_{k+1} = F xi, z_k = E xi. Per channel i, for every omega_h >= 0:

    sector at k       s0_i = h_k (k_i e_k - h_k) >= 0
    sector at k+1     s1_i = h_{k+1} (k_i e_{k+1} - h_{k+1}) >= 0
    dissipation       d_i  = (h_{k+1} - h_k)(e_{k+1} - (h_{k+1} + h_k) / (2 k_i)) >= 0

(the last is V_{k+1} - V_k <= e_{k+1}(h_{k+1} - h_k) for V = h^2 / (2 k_i)). With W(z) = z' P z:

    decrease    F'PF - E'PE + sum_i (a_i S0_i + b_i S1_i + c_i D_i) <= -t I,    a, b, c >= 0
    positivity  P - sum_i a'_i S0_i >= t I,                                     a' >= 0

so W(z_{k+1}) - W(z_k) <= -t |xi|^2 and W >= t |z|^2 on the sector set. omega_h enters neither:
the certificate covers every omega_h. Saturation: see :func:`saturation_statement` (z is built
from the outputs the plant receives).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from higs_cli.loop.lyapunov import LMICheck, sym_basis
from higs_cli.loop.problem import LoopData
from higs_cli.loop.sdp import LMIBlock, maximize_margin
from higs_cli.plant import StateSpace

_EPS = np.finfo(float).eps


@dataclass(frozen=True)
class SampledLoop:
    """The step map in scaled coordinates (x = T x^), as selection rows of xi."""

    Ad: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    delay: int
    n: int
    m: int

    @property
    def nz(self) -> int:
        return self.n + self.m * (self.delay + 1)

    @property
    def nxi(self) -> int:
        return self.nz + self.m

    def rows(self):
        n, m, d, nxi = self.n, self.m, self.delay, self.nxi
        eye = np.eye(nxi)
        X = eye[:n]
        hist = [eye[n + j * m:n + (j + 1) * m] for j in range(d + 1)]  # h_k, h_{k-1}, ..., h_{k-d}
        h1 = eye[self.nz:]
        x1 = self.Ad @ X + self.Bd @ hist[d]
        F = np.vstack([x1, h1] + hist[:d])
        E = eye[:self.nz]
        return X, hist, h1, x1, F, E


def sampled_loop(data: LoopData, sample_rate_hz: float, delay: int) -> SampledLoop:
    from higs_cli.lti import zoh

    dt = 1.0 / sample_rate_hz
    # ZOH of the plant in scaled coordinates and real time (similar to the original one: exact)
    ssz = StateSpace(data.A * data.w0, data.B * data.w0, data.C, np.zeros((data.m, data.m)))
    Ad, Bd = zoh(ssz, dt)
    return SampledLoop(Ad, Bd, data.C, int(delay), data.n, data.m)


def _sym(f: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Matrix of the quadratic form (f xi)(g xi)."""
    M = np.outer(f, g)
    return 0.5 * (M + M.T)


def constraint_forms(sl: SampledLoop, k_h: np.ndarray):
    """(S0, S1, D) per channel: the quadratic forms in xi that are >= 0 along the loop."""
    X, hist, h1, x1, _F, _E = sl.rows()
    e0 = sl.C @ X
    e1 = sl.C @ x1
    hk = hist[0]
    S0, S1, D = [], [], []
    for i, k in enumerate(k_h):
        S0.append(_sym(hk[i], k * e0[i] - hk[i]))
        S1.append(_sym(h1[i], k * e1[i] - h1[i]))
        D.append(_sym(h1[i] - hk[i], e1[i] - (h1[i] + hk[i]) / (2 * k)))
    return S0, S1, D


@dataclass(frozen=True)
class DiscreteLyapunov:
    P_hat: np.ndarray  # z^ = (x^, h...) coordinates
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    a_pos: np.ndarray
    t: float
    status: str
    check: LMICheck


def forms(sl: SampledLoop, k_h, P, a, b, c, a_pos) -> tuple[np.ndarray, np.ndarray]:
    """(decrease matrix, positivity matrix) from the variables (float, or object arrays of mpmath numbers)."""
    _X, _h, _h1, _x1, F, E = sl.rows()
    S0, S1, D = constraint_forms(sl, k_h)
    Md = F.T @ P @ F - E.T @ P @ E
    for i in range(sl.m):
        Md = Md + a[i] * S0[i] + b[i] * S1[i] + c[i] * D[i]
    nz = sl.nz
    Mp = P.copy()
    for i in range(sl.m):
        Mp = Mp - a_pos[i] * S0[i][:nz, :nz]
    return 0.5 * (Md + Md.T), 0.5 * (Mp + Mp.T)


def matrices(sl: SampledLoop, k_h, P, a, b, c, a_pos):
    """(decrease matrix, positivity matrix, their term sizes) rebuilt from the variables."""
    _X, _h, _h1, _x1, F, E = sl.rows()
    S0, S1, D = constraint_forms(sl, k_h)
    Md, Mp = forms(sl, k_h, P, a, b, c, a_pos)
    terms = [F.T @ P @ F, E.T @ P @ E] + [mult * Q for i in range(sl.m)
                                           for mult, Q in ((a[i], S0[i]), (b[i], S1[i]), (c[i], D[i]))]
    sd = float(sum(np.linalg.norm(t) for t in terms))
    sp = float(np.linalg.norm(P) + sum(a_pos[i] * np.linalg.norm(S0[i]) for i in range(sl.m)))
    return Md, Mp, sd, sp


def solve(sl: SampledLoop, k_h: np.ndarray) -> DiscreteLyapunov:
    """Maximize t (with ||P|| <= 1 fixing the scale) and check the result in float64."""
    m, nz, nxi = sl.m, sl.nz, sl.nxi
    _X, _h, _h1, _x1, F, E = sl.rows()
    S0, S1, D = constraint_forms(sl, k_h)
    basis = sym_basis(nz)
    nb = basis.shape[0]
    Fd, Fp, Fb = [], [], []
    for S in basis:
        Fd.append(-(F.T @ S @ F - E.T @ S @ E))
        Fp.append(S)
        Fb.append(-S)
    zd, zp = np.zeros((nxi, nxi)), np.zeros((nz, nz))
    for group in (S0, S1, D):
        for Q in group:
            Fd.append(-Q)
            Fp.append(zp)
            Fb.append(zp)
    for Q in S0:
        Fd.append(zd)
        Fp.append(-Q[:nz, :nz])
        Fb.append(zp)
    blocks = [LMIBlock(zd, np.array(Fd)), LMIBlock(zp, np.array(Fp)),
              LMIBlock(np.eye(nz), np.array(Fb), with_t=False)]
    lower = np.concatenate([np.full(nb, -np.inf), np.zeros(4 * m)])
    upper = np.full(nb + 4 * m, np.inf)
    sol = maximize_margin(blocks, lower, upper, t_max=1.0)
    P = np.einsum("k,kij->ij", sol.v[:nb], basis)
    mult = np.clip(sol.v[nb:], 0.0, None).reshape(4, m)
    Md, Mp, sd, sp = matrices(sl, k_h, P, *mult)
    dmax = float(np.linalg.eigvalsh(Md)[-1])
    pmin = float(np.linalg.eigvalsh(Mp)[0])
    td = 100.0 * nxi * _EPS * sd
    tp = 100.0 * nz * _EPS * sp
    chk = LMICheck(dmax, pmin, float(np.linalg.eigvalsh(P)[0]), td, tp, dmax / max(sd, 1e-300), pmin / max(sp, 1e-300))
    return DiscreteLyapunov(P, *mult, sol.t, sol.status, chk)


def P_original(data: LoopData, sl: SampledLoop, P_hat: np.ndarray) -> np.ndarray:
    """P in z = (x, h, ...) with the plant's own state coordinates."""
    n = sl.n
    S = np.eye(sl.nz)
    S[:n, :n] = data.Tinv
    P = S.T @ P_hat @ S
    return 0.5 * (P + P.T)


def saturation_statement(limit: np.ndarray) -> str:
    """What the certificate says about actuator saturation (``output_limit``).

    With v = sat(h) the output the plant receives (the HIGS state h itself is not clipped and keeps
    integrating), the sector at k and at k+1 and the discrete dissipation hold for v with the true
    e, in every clip case (a case analysis, checked by exact rational brute force in
    tests/loop/test_derivation.py). In the coordinates z = (x_k, v_k, ..., v_{k-d}) the saturated
    loop has the same step map and the same constraints, so the same P and multipliers certify it."""
    lim = np.asarray(limit, float)
    if not np.any(np.isfinite(lim)):
        return "no output limit"
    return ("with output_limit: the same certificate holds globally, with W evaluated on the applied "
            "(saturated) outputs v = sat(h): v satisfies the sector at k and k+1 and the discrete "
            "dissipation with the true e in every clip case, and the plant sees only v")
