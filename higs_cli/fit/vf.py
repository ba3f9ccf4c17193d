"""Relaxed vector fitting with one common pole set for every channel.

The method of Gustavsen & Semlyen (1999), with the relaxed non-triviality constraint of Gustavsen
(2006), written from the papers' equations:

1. With the current poles ``a_n``, find ``sigma(s) = d~ + sum_n c~_n phi_n(s)`` and, per channel,
   ``sum_n c_n phi_n(s) + d`` such that ``sigma(s) H(s) ~ sum_n c_n phi_n(s) + d`` in weighted least
   squares, with ``Re sum_k sigma(s_k) = K`` (relaxation) so that ``sigma = 0`` is excluded.
   Each channel's own unknowns are eliminated by a QR factorization, so only the common unknowns
   of ``sigma`` are solved jointly ("fast" VF).
2. The zeros of ``sigma`` are the new poles: the eigenvalues of ``A - b c~^T / d~`` in a real
   block form. Unstable poles are reflected into the left half plane.

Frequencies are normalised by the geometric mean of the band, and the LS columns are scaled to
unit norm; both only improve conditioning and do not change the answer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class VFResult:
    """Poles (rad/s, complex, one of each conjugate pair with Im > 0, then the real ones)."""

    poles: np.ndarray            # all poles, conjugates included, in rad/s
    iterations: int
    rms_rel: float               # weighted relative rms of the unconstrained fit with these poles
    converged: bool
    model: np.ndarray            # unconstrained fit at the data points (nf, p, m)


def initial_poles(w_lo: float, w_hi: float, modes: int, real: int = 0) -> np.ndarray:
    """Complex pairs log-spaced over the band with ``Re = -Im / 100``, plus ``real`` real poles."""
    beta = np.logspace(np.log10(w_lo), np.log10(w_hi), modes) if modes else np.zeros(0)
    pairs = np.concatenate([-beta / 100 + 1j * beta, -beta / 100 - 1j * beta])
    re = -np.logspace(np.log10(w_lo), np.log10(w_hi), real) if real else np.zeros(0)
    return np.concatenate([pairs, re.astype(complex)])


def split_poles(poles: np.ndarray, tol: float = 1e-10) -> tuple[np.ndarray, np.ndarray]:
    """(complex poles with Im > 0, real poles as floats)."""
    p = np.asarray(poles, complex)
    scale = np.maximum(np.abs(p), 1e-300)
    is_real = np.abs(p.imag) <= tol * scale
    upper = p[~is_real & (p.imag > 0)]
    return upper[np.argsort(np.abs(upper))], np.sort(p[is_real].real)[::-1]


def basis(s: np.ndarray, upper: np.ndarray, real: np.ndarray) -> np.ndarray:
    """Real-coefficient partial-fraction basis: per pair ``1/(s-a) + 1/(s-a*)`` and
    ``j/(s-a) - j/(s-a*)``, per real pole ``1/(s-a)``. Shape (nf, 2 * pairs + reals)."""
    cols = []
    for a in upper:
        u, v = 1 / (s - a), 1 / (s - np.conj(a))
        cols += [u + v, 1j * (u - v)]
    for a in real:
        cols.append(1 / (s - a))
    return np.stack(cols, axis=1) if cols else np.zeros((s.size, 0), complex)


def _real_form(upper: np.ndarray, real: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Real (A, b) whose ``(sI - A)^-1 b`` reproduces :func:`basis` column pairs (see module doc)."""
    n = 2 * upper.size + real.size
    A = np.zeros((n, n))
    b = np.zeros(n)
    for i, a in enumerate(upper):
        k = 2 * i
        A[k:k + 2, k:k + 2] = [[a.real, a.imag], [-a.imag, a.real]]
        b[k] = 2.0
    for i, a in enumerate(real):
        k = 2 * upper.size + i
        A[k, k] = a
        b[k] = 1.0
    return A, b


def _ri(M: np.ndarray) -> np.ndarray:
    """Stack real and imaginary parts of rows: complex (r, c) -> real (2r, c)."""
    return np.concatenate([M.real, M.imag], axis=0)


def _relocate(s: np.ndarray, H: np.ndarray, weight: np.ndarray, upper: np.ndarray, real: np.ndarray,
              extra: np.ndarray) -> np.ndarray:
    """One pole relocation step; returns the new poles (normalised units, conjugates included)."""
    Phi = basis(s, upper, real)
    N = Phi.shape[1]
    nf, nc = H.shape
    one = np.ones((nf, 1), complex)
    own = np.concatenate([Phi, one, extra], axis=1)          # per-channel unknowns c_i, d_i, extra
    n_own = own.shape[1]
    common = np.concatenate([Phi, one], axis=1)              # sigma's unknowns c~, d~
    blocks, rhs = [], []
    for i in range(nc):
        wi = weight[:, None]
        A = _ri(np.concatenate([wi * own, -(wi * H[:, i:i + 1]) * common], axis=1))
        scale = np.linalg.norm(A, axis=0)
        scale[scale == 0] = 1.0
        R = np.linalg.qr(A / scale, mode="r")
        blocks.append(R[n_own:n_own + N + 1, n_own:] * scale[n_own:])  # rows acting on common only
        rhs.append(np.zeros(blocks[-1].shape[0]))
    # relaxation: Re sum_k sigma(s_k) = nf, weighted like one channel's worth of rows
    lam = np.linalg.norm(weight[:, None] * H) / nf
    blocks.append(lam * np.real(common.sum(axis=0))[None, :])
    rhs.append(np.array([lam * nf]))
    M = np.concatenate(blocks, axis=0)
    y = np.concatenate(rhs)
    cs = np.linalg.norm(M, axis=0)
    cs[cs == 0] = 1.0
    x = np.linalg.lstsq(M / cs, y, rcond=None)[0] / cs
    c_t, d_t = x[:N], x[N]
    if abs(d_t) < 1e-8:  # sigma's constant nearly zero: keep it away from 0 (Gustavsen 2006, sec. III)
        d_t = 1e-8 if d_t >= 0 else -1e-8
    A, b = _real_form(upper, real)
    z = np.linalg.eigvals(A - np.outer(b, c_t) / d_t)
    return np.where(z.real > 0, -z.real + 1j * z.imag, z)  # reflect unstable poles


def fit_residues(s: np.ndarray, H: np.ndarray, weight: np.ndarray, upper: np.ndarray, real: np.ndarray,
                 extra: np.ndarray) -> np.ndarray:
    """Unconstrained per-channel LS with fixed poles; returns the fitted values (nf, nc)."""
    own = np.concatenate([basis(s, upper, real), np.ones((s.size, 1)), extra], axis=1)
    A = _ri(weight[:, None] * own)
    scale = np.linalg.norm(A, axis=0)
    scale[scale == 0] = 1.0
    Y = _ri(weight[:, None] * H)
    X = np.linalg.lstsq(A / scale, Y, rcond=None)[0] / scale[:, None]
    return own @ X


def vector_fit(omega: np.ndarray, response: np.ndarray, poles0: np.ndarray, *, weight: np.ndarray,
               rigid_body: bool = False, iterations: int = 30, tol: float = 1e-7,
               progress: Callable[[int, int, float], None] | None = None,
               pole_channels: str = "all") -> VFResult:
    """Relaxed VF of ``response`` (nf, p, m) at ``omega`` (rad/s) with common poles.

    Parameters
    ----------
    poles0 : complex array
        Starting poles in rad/s (conjugate pairs complete).
    weight : (nf,) array
        LS weight per frequency point (e.g. ``1 / ||H_k||`` for a relative fit).
    rigid_body : bool
        Add a fixed ``1/s^2`` term to every channel (a double pole at the origin).
    progress : callable(iteration, total, rms), optional
    pole_channels : {"all", "upper"}
        Channels the pole relocation uses: all, or (square data) the upper triangle with the
        diagonal, which carries every pole of a reciprocal system at about half the cost.
        The residues are always fitted to every channel.
    """
    omega = np.asarray(omega, float)
    nf, p, m = response.shape
    w0 = float(np.sqrt(omega[0] * omega[-1]))
    s = 1j * omega / w0
    H = response.reshape(nf, p * m)
    Hp = H
    if pole_channels == "upper" and p == m:
        Hp = H[:, [i * m + j for i in range(p) for j in range(i, m)]]
    extra = (1 / s**2)[:, None] if rigid_body else np.zeros((nf, 0), complex)
    upper, real = split_poles(np.asarray(poles0, complex) / w0)
    it, rms, converged, fit = 0, np.inf, False, None
    for it in range(1, iterations + 1):
        new = _relocate(s, Hp, weight, upper, real, extra)
        nu, nr = split_poles(new)
        change = _pole_change(upper, real, nu, nr)
        upper, real = nu, nr
        fit = fit_residues(s, H, weight, upper, real, extra)
        rms = float(np.sqrt(np.mean(np.abs(weight[:, None] * (fit - H)) ** 2) / np.mean(np.abs(weight[:, None] * H) ** 2)))
        if progress is not None:
            progress(it, iterations, rms)
        if change < tol:
            converged = True
            break
    if fit is None:
        fit = fit_residues(s, H, weight, upper, real, extra)
    allp = np.concatenate([upper, np.conj(upper), real.astype(complex)]) * w0
    return VFResult(allp, it, rms, converged, fit.reshape(nf, p, m))


def _pole_change(u0: np.ndarray, r0: np.ndarray, u1: np.ndarray, r1: np.ndarray) -> float:
    """Largest relative change of the sorted poles (inf when the pole pattern changed)."""
    if u0.size != u1.size or r0.size != r1.size:
        return np.inf
    a = np.concatenate([u0, r0.astype(complex)])
    b = np.concatenate([u1, r1.astype(complex)])
    if a.size == 0:
        return 0.0
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))
