"""Linear pieces of the continuous-time HIGS loop: mode matrices and input exosystems.

Between events the closed loop is linear in every mode. The engine works with the augmented
vector ``v = [x, x_h, xi]``: plant state ``x`` (n), one HIGS state per element ``x_h`` (n_h), and
the state ``xi`` of an exosystem ``dxi/dt = S xi``, ``w = H xi`` that generates the scenario input
exactly on each input segment. So ``dv/dt = M(mode) v`` on an arc, solved by matrix exponentials.

Element outputs (``r_j``, a linear form of ``v``): integrator mode ``r_j = x_h,j``, gain mode
``r_j = k_j e_j``. Multi-HIGS: ``e_j = C_j x``, ``u = r + w``. Cascade: ``e_1 = C x``, ``e_2 = r_1``,
``u = r_2 + w``. The HIGS state of a gain-mode element is carried with ``dx_h = k de/dt`` so that it
stays equal to ``k e``; the plant input uses ``k e`` itself, so round-off in ``x_h`` never feeds back.
With ``D = 0``, ``de/dt`` is a linear form of ``v`` (``E M``): exact, no algebraic loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from higs_cli.controller import Controller
from higs_cli.errors import ArgumentError, InputError
from higs_cli.plant import StateSpace
from higs_cli.sim.scenarios import Scenario
from higs_cli.sim.trajectory import MODE_GAIN, MODE_INTEGRATOR

N_FINE = 16      # fine sub-steps per guard-sampling step
N_CHUNK = 64     # guard-sampling steps propagated per vectorized chunk


@dataclass(frozen=True)
class Exo:
    """Exosystem of one scenario kind: ``dxi = S xi``, ``w = H xi``; ``segments`` (t0, t1, xi0)."""

    S: np.ndarray
    H: np.ndarray
    segments: tuple[tuple[float, float, np.ndarray], ...]
    omega: float          # fastest input frequency, rad/s (0 for piecewise constant inputs)
    exact: bool           # False for the chirp (piecewise quintic Hermite interpolation)


def _sine_exo(sc: Scenario, m: int, T: float) -> Exo:
    Om = 2 * np.pi * sc.frequency_hz
    S = np.array([[0.0, Om], [-Om, 0.0]])
    H = sc.amplitude * sc._mask(m)[:, None] * np.array([[1.0, 0.0]])
    knots = sorted({0.0, T} | ({sc.start_s} if 0 < sc.start_s < T else set()))
    segs = []
    for a, b in zip(knots[:-1], knots[1:]):
        if a + 1e-15 < sc.start_s:
            xi = np.zeros(2)
        else:
            ph = Om * (a - sc.start_s)
            xi = np.array([np.sin(ph), np.cos(ph)])
        segs.append((a, b, xi))
    return Exo(S, H, tuple(segs), Om, True)


def _file_exo(sc: Scenario, m: int, T: float) -> Exo:
    # w is the piecewise-linear interpolation of the file (np.interp, constant outside): exact.
    S = np.zeros((2 * m, 2 * m))
    S[:m, m:] = np.eye(m)
    H = np.hstack([np.eye(m), np.zeros((m, m))])
    ft = np.asarray(sc.file_t, float)
    knots = np.unique(np.concatenate([[0.0, T], ft[(ft > 0) & (ft < T)]]))
    W = sc.input_at(knots, m)
    segs = []
    for i in range(knots.size - 1):
        a, b = knots[i], knots[i + 1]
        slope = (W[i + 1] - W[i]) / (b - a)
        segs.append((float(a), float(b), np.concatenate([W[i], slope])))
    return Exo(S, H, tuple(segs), 0.0, True)


def _chirp_derivs(sc: Scenario, t: float) -> np.ndarray:
    """Unit-amplitude chirp s = sin(phi) and its first two derivatives at t."""
    f0, f1, T = sc.frequency_hz, sc.f1_hz, sc.duration_s
    tau = t - sc.start_s
    if tau < 0:
        return np.zeros(3)
    ph = 2 * np.pi * (f0 * tau + 0.5 * (f1 - f0) / T * tau ** 2)
    d1 = 2 * np.pi * (f0 + (f1 - f0) / T * tau)
    d2 = 2 * np.pi * (f1 - f0) / T
    return np.array([np.sin(ph), np.cos(ph) * d1, -np.sin(ph) * d1 ** 2 + np.cos(ph) * d2])


_QUINTIC = np.array([[1.0, 1.0, 1.0], [3.0, 4.0, 5.0], [6.0, 12.0, 20.0]])


def _chirp_exo(sc: Scenario, m: int, T: float) -> Exo:
    # Quintic Hermite interpolation (value, slope, curvature at both knots) with knot spacing
    # 0.2 / omega_max: interpolation error ~ (omega h)^6 / 46080 ~ 1.4e-9 of the amplitude.
    wmax = 2 * np.pi * max(sc.frequency_hz, sc.f1_hz)
    # scaled state q_i = c_i h^i (all of the order of the amplitude): dq_i/dt = (i + 1) q_{i+1} / h
    n_seg = max(1, int(np.ceil(T * wmax / 0.2)))
    h0 = T / n_seg
    S = np.diag(np.arange(1.0, 6.0) / h0, 1)
    H = sc.amplitude * sc._mask(m)[:, None] * np.eye(1, 6)
    knots = np.linspace(0.0, T, n_seg + 1)
    if 0 < sc.start_s < T:
        knots = np.unique(np.concatenate([knots, [sc.start_s]]))
    segs = []
    for a, b in zip(knots[:-1], knots[1:]):
        h = b - a
        d0 = _chirp_derivs(sc, a + (1e-15 if a == sc.start_s else 0.0))
        d1 = _chirp_derivs(sc, b) if b > sc.start_s else np.zeros(3)
        # coefficients q_i = c_i h^i of the quintic in sigma = tau / h (well scaled)
        q = np.zeros(6)
        q[:3] = d0 * np.array([1.0, h, 0.5 * h * h])
        r1 = d1 * np.array([1.0, h, h * h])
        rhs = r1 - np.array([q[0] + q[1] + q[2], q[1] + 2 * q[2], 2 * q[2]])
        q[3:] = np.linalg.solve(_QUINTIC, rhs)
        # xi: the same coefficients on the common scale h0 (dq_i/dt = (i + 1) q_{i+1} / h0)
        segs.append((float(a), float(b), q * (h0 / h) ** np.arange(6)))
    return Exo(S, H, tuple(segs), wmax, False)


def build_exo(sc: Scenario, m: int) -> Exo:
    """The exosystem and input segments of a scenario on [0, duration]."""
    T = float(sc.duration_s)
    if sc.kind in ("pulse", "step", "initial"):
        bp = sc.breakpoints()
        knots = np.unique(np.concatenate([[0.0, T], bp[(bp > 0) & (bp < T)]]))
        mids = 0.5 * (knots[:-1] + knots[1:])
        W = sc.input_at(mids, m)
        segs = tuple((float(a), float(b), W[i].copy()) for i, (a, b) in enumerate(zip(knots[:-1], knots[1:])))
        return Exo(np.zeros((m, m)), np.eye(m), segs, 0.0, True)
    if sc.kind == "sine":
        return _sine_exo(sc, m, T)
    if sc.kind == "file":
        return _file_exo(sc, m, T)
    if sc.kind == "chirp":
        return _chirp_exo(sc, m, T)
    raise ArgumentError("scenario", f"unknown scenario kind {sc.kind!r}")


@dataclass
class ModeData:
    """Matrices of one mode tuple (cached by :class:`LoopModel`)."""

    M: np.ndarray          # (nv, nv) dv/dt = M v
    E: np.ndarray          # (n_h, nv) HIGS inputs e = E v
    dE: np.ndarray         # (n_h, nv) de/dt = dE v
    U: np.ndarray          # (m, nv) plant input u = U v
    R: np.ndarray          # (n_h, nv) element outputs
    PF: np.ndarray | None = None     # (N_FINE, nv, nv) powers of expm(M hf)
    PC: np.ndarray | None = None     # (N_CHUNK, nv, nv) powers of expm(M hs)
    blocks: tuple[slice, ...] = ()   # x, x_h, xi parts of v (for round-off tolerances)
    bmat: np.ndarray | None = None   # (nv, n_blocks) block indicator
    block_starts: np.ndarray | None = None
    norm1: float = 0.0               # ||M||_1, bounds the Taylor truncation


@dataclass
class LoopModel:
    """The closed (or open) loop in augmented coordinates, with a per-mode cache."""

    ss: StateSpace
    ctype: str | None
    k: np.ndarray
    om: np.ndarray
    exo: Exo
    n: int
    nh: int
    nv: int
    cache: dict = field(default_factory=dict)

    @classmethod
    def build(cls, ss: StateSpace, controller: Controller | None, scenario: Scenario,
              source: str = "plant") -> "LoopModel":
        n, m, p = ss.n_states, ss.n_inputs, ss.n_outputs
        if controller is None:
            ctype, k, om = None, np.zeros(0), np.zeros(0)
        else:
            ctype = controller.type
            if np.any(np.asarray(ss.D) != 0):
                raise InputError(source, "state_space.D", "the continuous engine needs D = 0 in a closed loop "
                                 "(a feedthrough makes e depend on u: an algebraic loop through the HIGS)")
            k = np.asarray(controller.k_h, float)
            om = np.asarray(controller.omega_h, float)
            nh_need = p if ctype == "multi_higs" else (1 if ctype == "higs" else 2)
            if p != m or k.size != nh_need or om.size != nh_need or (ctype != "multi_higs" and p != 1):
                raise InputError("controller", "controller.k_h",
                                 f"a {ctype} controller with {k.size} gain(s) does not fit a plant with "
                                 f"{p} outputs x {m} inputs")
            if np.any(k <= 0) or np.any(om < 0):
                raise InputError("controller", "controller.k_h", "k_h > 0 and omega_h >= 0 expected")
        exo = build_exo(scenario, m)
        nh = k.size
        return cls(ss, ctype, k, om, exo, n, nh, n + nh + exo.S.shape[0])

    def mode(self, modes: tuple[int, ...]) -> ModeData:
        md = self.cache.get(modes)
        if md is None:
            md = self._assemble(modes)
            self.cache[modes] = md
        return md

    def _assemble(self, modes: tuple[int, ...]) -> ModeData:
        n, nh, nv = self.n, self.nh, self.nv
        A, B, C = self.ss.A, self.ss.B, self.ss.C
        m = B.shape[1]
        Wrow = np.zeros((m, nv))
        Wrow[:, n + nh:] = self.exo.H
        Xrow = np.zeros((n, nv))
        Xrow[:, :n] = np.eye(n)
        unit = np.eye(nv)
        E = np.zeros((nh, nv))
        R = np.zeros((nh, nv))
        for j in range(nh):
            if self.ctype == "cascade_higs" and j == 1:
                E[j] = R[0]
            else:
                E[j, :n] = C[j if self.ctype == "multi_higs" else 0]
            R[j] = unit[n + j] if modes[j] == MODE_INTEGRATOR else self.k[j] * E[j]
        if self.ctype is None:
            U = Wrow.copy()
        elif self.ctype == "cascade_higs":
            U = R[1:2] + Wrow
        else:
            U = R + Wrow
        M = np.zeros((nv, nv))
        M[:n] = A @ Xrow + B @ U
        M[n + nh:, n + nh:] = self.exo.S
        with np.errstate(over="ignore", invalid="ignore"):  # huge gains: the engine refuses a non-finite M in one line
            for j in range(nh):   # in element order: the cascade's e_2 derivative needs row 0 first
                if modes[j] == MODE_INTEGRATOR:
                    M[n + j] = self.om[j] * E[j]
                else:
                    M[n + j] = self.k[j] * (E[j] @ M)
            dE = E @ M
        blocks = tuple(b for b in (slice(0, n), slice(n, n + nh), slice(n + nh, nv)) if b.stop > b.start)
        bmat = np.zeros((nv, len(blocks)))
        for i, b in enumerate(blocks):
            bmat[b, i] = 1.0
        return ModeData(M=M, E=E, dE=dE, U=U, R=R, blocks=blocks, bmat=bmat,
                        block_starts=np.array([b.start for b in blocks]), norm1=float(np.linalg.norm(M, 1)))

    def _probe_modes(self) -> list[tuple[int, ...]]:
        """All mode tuples for up to 6 elements; else all-integrator, all-gain and single flips."""
        from itertools import product

        nh = self.nh
        if nh <= 6:
            return [tuple(mm) for mm in product((MODE_INTEGRATOR, MODE_GAIN), repeat=nh)]
        out = [(MODE_INTEGRATOR,) * nh, (MODE_GAIN,) * nh]
        for j in range(nh):
            for base in (MODE_INTEGRATOR, MODE_GAIN):
                mm = [base] * nh
                mm[j] = MODE_GAIN if base == MODE_INTEGRATOR else MODE_INTEGRATOR
                out.append(tuple(mm))
        return out

    def spectral_speed(self) -> tuple[float, float]:
        """(largest |eigenvalue|, largest ||M||_1) over the modes, with the input frequency (rad/s).

        The eigenvalues set the guard-sampling step; the norm bounds it too, so that the Taylor
        series of the exact arc stays well conditioned on a fine sub-step.
        """
        sp = float(np.max(np.abs(np.linalg.eigvals(self.ss.A)), initial=0.0)) if self.n else 0.0
        nrm = 0.0
        nz = self.n + self.nh
        for modes in self._probe_modes():
            md = self.mode(modes)
            sp = max(sp, float(np.max(np.abs(np.linalg.eigvals(md.M[:nz, :nz])), initial=0.0)))
            nrm = max(nrm, md.norm1)
        # omega_h itself is not a rate (omega_h / k_h is); the mode matrices carry its effect
        return max(sp, self.exo.omega), nrm

    def prepare(self, md: ModeData, hs: float) -> None:
        """Cache the fine and chunk propagators of one mode for step ``hs``."""
        from scipy.linalg import expm

        if md.PF is not None:
            return
        nv = self.nv
        PF = np.empty((N_FINE, nv, nv))
        PF[0] = expm(md.M * (hs / N_FINE))
        for i in range(1, N_FINE):
            PF[i] = PF[0] @ PF[i - 1]
        PC = np.empty((N_CHUNK, nv, nv))
        PC[0] = expm(md.M * hs)
        for i in range(1, N_CHUNK):
            PC[i] = PC[0] @ PC[i - 1]
        md.PF, md.PC = PF, PC


def taylor(M: np.ndarray, v: np.ndarray, tau_max: float, norm1: float | None = None) -> np.ndarray:
    """Coefficients ``K[i] = M^i v / i!`` so that ``exp(M tau) v = sum_i K[i] tau^i`` (tau <= tau_max).

    Used only on sub-steps where ``||M|| tau_max`` is small, so the series converges to
    round-off in a few terms: this is the exact arc formula the root finder works on. The number
    of terms comes from the a-priori bound ``(||M|| tau)^i / i! <= 1e-18``.
    """
    x = (float(np.linalg.norm(M, 1)) if norm1 is None else norm1) * tau_max
    nt, term = 1, 1.0
    while nt < 60 and (nt < 4 or term > 1e-18):
        term *= x / nt
        nt += 1
    K = np.empty((nt, v.size))
    K[0] = v
    for i in range(1, nt):
        K[i] = (M @ K[i - 1]) / i
    return K


def powers(tau: np.ndarray | float, nt: int) -> np.ndarray:
    """``tau^i`` for i < nt, shape (len(tau), nt)."""
    tau = np.atleast_1d(np.asarray(tau, float))
    return tau[:, None] ** np.arange(nt)[None, :]
