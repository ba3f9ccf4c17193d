"""The HIGS element in the frequency domain: describing functions (docs/theory.md §5).

Closed forms
------------
``describing_function``  first harmonic of the HIGS under ``e = sin(wt)`` (Deenen et al., ACC 2017),
                         evaluated in a cancellation-free real form.
``hosidf``               odd higher harmonics (even ones vanish by half-wave symmetry).
``multi_df``             a multi-HIGS: the diagonal of single-HIGS describing functions.

Numerical (periodic steady state of the simulated element alone)
----------------------------------------------------------------
``element_harmonics_sim`` / ``cascade_harmonics_sim``  exact event-driven response of the continuous
    element (integrator arcs are closed-form integrals, switching instants by root finding),
    projected on harmonics by Gauss-Legendre quadrature over one period.
``cascade_df``   first harmonic of two HIGS in series (``e2 = x1``, ``u = x2``); no closed form exists.
``sampled_df``   first harmonic of the integrate-then-project sampled HIGS (docs/theory.md §6).

All describing functions are amplitude independent and referenced to ``e = sin(wt)``: a value
``H`` means the harmonic ``Re(H) sin(n w t) + Im(H) cos(n w t)`` of the output.
Time is measured in the phase ``theta = w t``; the element's integrator rate is ``r = omega_h / w``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from higs_cli.display import Display
from higs_cli.errors import ArgumentError

CLEGG_MAGNITUDE = float(np.hypot(1.0, 4.0 / np.pi))        # |1 + 4j/pi| = 1.6195
CLEGG_PHASE_DEG = float(np.degrees(np.arctan2(4.0 / np.pi, 1.0)) - 90.0)  # -38.146 deg


def _check(k_h: float, omega_h: float) -> None:
    if not (np.isfinite(k_h) and k_h > 0):
        raise ArgumentError("k_h", f"expected a finite number > 0, got {k_h}")
    if not (np.isfinite(omega_h) and omega_h >= 0):
        raise ArgumentError("omega_h", f"expected a finite number >= 0, got {omega_h}")


# ------------------------------------------------------------------ closed forms
def describing_function(k_h: float, omega_h: float, omega: Any) -> np.ndarray:
    """First-harmonic describing function ``D(j omega)`` of a HIGS (closed form).

    Parameters
    ----------
    k_h, omega_h : float
        Gain (> 0) and integrator frequency (>= 0, rad/s).
    omega : array_like
        Frequencies in rad/s (>= 0).

    Returns
    -------
    complex ndarray, same shape as ``omega``.

    Notes
    -----
    With ``t = tan(gamma/2) = k_h w / omega_h`` the real form (docs/theory.md §5) reads
    ``D = (k_h/pi) [2 atan(1/t) + 2/(t + 1/t) + 2j (1/(1+t^2) - atan(t)/t)]``; the imaginary
    bracket cancels to ``-2t^2/3`` at low frequency, so it is evaluated by its series there.
    """
    _check(k_h, omega_h)
    w = np.asarray(omega, dtype=float)
    if np.any(w < 0) or not np.all(np.isfinite(w)):
        raise ArgumentError("omega", "expected finite frequencies >= 0 (rad/s)")
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # t * t -> inf is the right limit
        t = k_h * w / omega_h if omega_h > 0 else np.full(w.shape, np.inf)
        re = 2.0 * np.arctan(1.0 / t) + 2.0 / (t + 1.0 / t)
        im = 2.0 * (1.0 / (1.0 + t * t) - np.arctan(t) / t)
    small = t < 0.05
    if np.any(small):
        ts = t[small] ** 2
        n = np.arange(1, 10)
        series = ((-1.0) ** n * (2 * n / (2 * n + 1.0)))[None, :] * ts[:, None] ** n[None, :]
        im = np.array(im, copy=True)
        im[small] = 2.0 * series.sum(axis=1)
    re = np.where(t == 0, np.pi, re)
    re = np.where(np.isinf(t), 0.0, re)
    im = np.where(np.isinf(t), 0.0, im)
    return (k_h / np.pi) * (re + 1j * im)


def describing_function_complex_form(k_h: float, omega_h: float, omega: Any) -> np.ndarray:
    """The published complex form of the DF (for cross-checking; needs ``omega > 0``)."""
    w = np.asarray(omega, dtype=float)
    g = 2.0 * np.arctan2(k_h * w, omega_h)
    e1, e2 = np.exp(-1j * g), np.exp(-2j * g)
    integ = g / np.pi + 1j * (e2 - 1) / (2 * np.pi) - 4j * (e1 - 1) / (2 * np.pi)
    gain = (np.pi - g) / np.pi + 1j * (e2 - 1) / (2 * np.pi)
    return omega_h / (1j * w) * integ + k_h * gain


def hosidf(k_h: float, omega_h: float, omega: Any, n: int) -> np.ndarray:
    """n-th harmonic of the HIGS output under ``e = sin(wt)`` (higher-order sinusoidal input DF).

    ``n = 1`` is :func:`describing_function`; even ``n`` give exactly 0 (half-wave symmetry);
    odd ``n >= 3`` use the closed-form projections of docs/theory.md §5.
    """
    _check(k_h, omega_h)
    n = int(n)
    if n < 1:
        raise ArgumentError("n", f"expected a harmonic order >= 1, got {n}")
    w = np.asarray(omega, dtype=float)
    if n == 1:
        return describing_function(k_h, omega_h, w)
    if n % 2 == 0:
        return np.zeros(w.shape, dtype=complex)
    g = 2.0 * np.arctan2(k_h * w, omega_h)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(w > 0, omega_h / w, 0.0)
    p, m = n + 1, n - 1
    is_int = (1 - np.cos(n * g)) / n - ((1 - np.cos(p * g)) / p + (1 - np.cos(m * g)) / m) / 2
    ic_int = np.sin(n * g) / n - (np.sin(p * g) / p + np.sin(m * g) / m) / 2
    is_gain = -(np.sin(m * g) / m - np.sin(p * g) / p) / 2
    ic_gain = ((np.cos(p * g) - 1) / p - (np.cos(m * g) - 1) / m) / 2
    b = (2 / np.pi) * (r * is_int + k_h * is_gain)
    a = (2 / np.pi) * (r * ic_int + k_h * ic_gain)
    return np.where(w > 0, b + 1j * a, 0.0)


def multi_df(k_h: Any, omega_h: Any, omega: Any) -> np.ndarray:
    """Describing function of a multi-HIGS: ``(nf, c, c)`` diagonal, one HIGS per channel."""
    k = np.atleast_1d(np.asarray(k_h, dtype=float))
    wh = np.atleast_1d(np.asarray(omega_h, dtype=float))
    if k.shape != wh.shape or k.ndim != 1:
        raise ArgumentError("omega_h", "expected one value per channel, like k_h")
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    out = np.zeros((w.size, k.size, k.size), dtype=complex)
    for i in range(k.size):
        out[:, i, i] = describing_function(k[i], wh[i], w)
    return out


# ------------------------------------------------------------------ exact continuous element
class _Sine:
    """The input ``e = sin(theta)``: value, right derivative and exact integrals."""

    breaks = np.empty(0)

    @staticmethod
    def value(t):
        return np.sin(t)

    @staticmethod
    def deriv(t):
        return np.cos(t)

    @staticmethod
    def idiff(t, ta):  # int_ta^t sin, written without cancellation for t close to ta
        return 2.0 * np.sin(0.5 * (t + ta)) * np.sin(0.5 * (t - ta))

    @staticmethod
    def i2diff(t, ta):  # int_ta^t (int_ta^s sin) ds
        return (t - ta) * np.cos(ta) - (np.sin(t) - np.sin(ta))


class _Response:
    """Piecewise-exact output of one HIGS driven by ``sig`` (also usable as an input signal).

    Segment i starts at ``ta[i]`` with state ``xa[i]``; ``gain[i]`` tells the mode; ``ca[i]`` is the
    running integral of the output at ``ta[i]`` (so that a second HIGS can integrate it exactly).
    """

    def __init__(self, k: float, r: float, sig: Any):
        self.k, self.r, self.sig = k, r, sig
        self.ta: list[float] = []
        self.xa: list[float] = []
        self.gain: list[bool] = []
        self.ca: list[float] = []
        self._arr: tuple[np.ndarray, ...] | None = None

    def _seg(self, t):
        if self._arr is None or self._arr[0].size != len(self.ta):  # rebuilt only after new segments
            self._arr = tuple(np.asarray(v) for v in (self.ta, self.xa, self.gain, self.ca))
        ta, xa, gain, ca = self._arr
        t = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(ta, t, side="right") - 1, 0, ta.size - 1)
        return t, ta[i], xa[i], gain[i], ca[i]

    def value(self, t):
        t, ta, xa, g, _ = self._seg(t)
        return np.where(g, self.k * self.sig.value(t), xa + self.r * self.sig.idiff(t, ta))

    def deriv(self, t):
        t, _, _, g, _ = self._seg(t)
        return np.where(g, self.k * self.sig.deriv(t), self.r * self.sig.value(t))

    def integral(self, t):
        t, ta, xa, g, ca = self._seg(t)
        return ca + np.where(g, self.k * self.sig.idiff(t, ta),
                             xa * (t - ta) + self.r * self.sig.i2diff(t, ta))

    def idiff(self, t, ta):
        return self.integral(t) - self.integral(ta)

    @property
    def breaks(self) -> np.ndarray:
        return np.union1d(np.asarray(self.ta), self.sig.breaks)


def _first_fall(f, a: float, b: float, breaks: np.ndarray, h: float, start: float = 1e-7) -> float | None:
    """First point in (a + start*h, b] where ``f`` (positive just after a) becomes negative, or None."""
    from scipy.optimize import brentq

    grid = np.arange(a + h, b, h)
    grid = np.union1d(np.concatenate(([a + start * h], grid, [b])), breaks[(breaks > a) & (breaks < b)])
    vals = f(grid)
    neg = np.nonzero(vals < 0)[0]
    if neg.size == 0:
        return None
    j = neg[0]
    if j == 0:
        return float(grid[0])
    return brentq(lambda s: float(f(s)), grid[j - 1], grid[j], xtol=1e-15, rtol=8.9e-16, maxiter=200)


def _simulate(k: float, r: float, sig: Any, t0: float, t1: float, x0: float) -> _Response:
    """Event-driven, exact-between-events HIGS response to ``sig`` on ``[t0, t1]`` (docs/theory.md §7)."""
    out = _Response(k, r, sig)
    h = np.pi / 128
    t, x, c, gain, dwell = t0, x0, 0.0, False, 1e-7
    e0 = float(sig.value(t))
    s = np.sign(e0) if e0 != 0 else np.sign(float(sig.value(t + 1e-6 * h)))
    while t < t1:
        out.ta.append(t), out.xa.append(x), out.gain.append(gain), out.ca.append(c)
        if not gain:
            ta, xa = t, x
            guard = lambda u, ta=ta, xa=xa: s * (k * sig.value(u) - xa - r * sig.idiff(u, ta))  # noqa: B023, E731
            tn = _first_fall(guard, t, t1, sig.breaks, h, dwell)
            if tn is None:
                break
            xn = float(k * sig.value(tn))
            if abs(xn) <= 1e-14 * k:  # reached e = 0 with x = 0 (omega_h = 0): new half wave
                xn, s = 0.0, -s
            else:
                gain = True
        else:
            zero = lambda u: s * sig.value(u)  # noqa: B023, E731
            leave = lambda u: s * (r * sig.value(u) - k * sig.deriv(u))  # noqa: B023, E731
            tz = _first_fall(zero, t, t1, sig.breaks, h)
            tq = _first_fall(leave, t, t1, sig.breaks, h)
            if tz is None and tq is None:
                break
            dwell = 1e-7
            if tq is None or (tz is not None and tz <= tq):
                tn, xn, s = tz, 0.0, -s
            else:
                # tangential exit: the guard starts with zero value and slope, so its sign is round-off
                # for a while; a minimum dwell (docs/theory.md §7) avoids numerical chattering
                tn, xn, dwell = tq, float(k * sig.value(tq)), 1e-3
            gain = False
        # running integral, needed only when this output drives another HIGS
        c = float(out.integral(tn)) if hasattr(sig, "i2diff") else float("nan")
        t, x = tn, xn
    return out


_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


def _positive(omega: Any) -> np.ndarray:
    w = np.atleast_1d(np.asarray(omega, dtype=float)).ravel()
    if not np.all(np.isfinite(w) & (w > 0)):
        raise ArgumentError("omega", "expected finite frequencies > 0 (rad/s) for a simulated describing function")
    return w


def _project(resp: _Response, a: float, b: float, ns: tuple[int, ...], scale: float) -> np.ndarray:
    """``scale * int_a^b u(theta) [sin(n theta) + j cos(n theta)] dtheta`` for each n (Gauss-Legendre)."""
    edges = np.union1d([a, b], resp.breaks[(resp.breaks > a) & (resp.breaks < b)])
    pieces = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = max(1, int(np.ceil((hi - lo) / (np.pi / 16))))
        pieces.append(np.linspace(lo, hi, m + 1))
    lo = np.concatenate([p[:-1] for p in pieces])
    hi = np.concatenate([p[1:] for p in pieces])
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    th = (mid[:, None] + half[:, None] * _GL_X[None, :]).ravel()
    wq = (half[:, None] * _GL_W[None, :]).ravel()
    u = resp.value(th)
    return np.array([scale * np.sum(wq * u * (np.sin(n * th) + 1j * np.cos(n * th))) for n in ns])


def element_harmonics_sim(k_h: float, omega_h: float, omega: Any, ns: tuple[int, ...] = (1,), *,
                          theta0: float = 0.0, x0: float = 0.0, periods: int = 2) -> np.ndarray:
    """Harmonics of the simulated continuous HIGS under ``e = sin(wt)``, shape ``(nf, len(ns))``.

    The element starts at phase ``theta0`` with state ``x0`` (inside the sector), runs ``periods``
    input periods, and the last full period is projected. The state resets at every zero
    crossing of ``e``, so the transient is gone after the first one.
    """
    _check(k_h, omega_h)
    w = _positive(omega)
    res = np.empty((w.size, len(ns)), dtype=complex)
    for i, wi in enumerate(w):
        t1 = theta0 + 2 * np.pi * periods
        resp = _simulate(k_h, omega_h / wi, _Sine, theta0, t1, x0)
        res[i] = _project(resp, t1 - 2 * np.pi, t1, ns, 1 / np.pi)
    return res


def cascade_harmonics_sim(k1: float, k2: float, omega1: float, omega2: float, omega: Any,
                          ns: tuple[int, ...] = (1,)) -> np.ndarray:
    """Odd harmonics of the simulated continuous cascade (``e2 = x1``, ``u = x2``), ``(nf, len(ns))``.

    Both states are zero at a zero crossing of ``e`` (the sector shrinks to ``{0}``), so one half
    period from ``theta = 0`` is the periodic steady state; half-wave symmetry doubles it.
    """
    _check(k1, omega1), _check(k2, omega2)
    if any(n % 2 == 0 for n in ns):
        raise ArgumentError("ns", "expected odd harmonic orders (the half-period projection gives odd harmonics only)")
    w = _positive(omega)
    res = np.empty((w.size, len(ns)), dtype=complex)
    for i, wi in enumerate(w):
        stage1 = _simulate(k1, omega1 / wi, _Sine, 0.0, np.pi, 0.0)
        stage2 = _simulate(k2, omega2 / wi, stage1, 0.0, np.pi, 0.0)
        res[i] = _project(stage2, 0.0, np.pi, ns, 2 / np.pi)
    return res


def cascade_df(k1: float, k2: float, omega1: float, omega2: float, omega: Any) -> np.ndarray:
    """First-harmonic DF of two HIGS in series, from the simulated periodic steady state."""
    w = np.asarray(omega, dtype=float)
    return cascade_harmonics_sim(k1, k2, omega1, omega2, w.ravel(), (1,))[:, 0].reshape(w.shape)


# ------------------------------------------------------------------ sampled element
def _sampled_sums(k, whT, wT, n_phase):  # pragma: no cover - compiled by numba
    """Offset-averaged sums of ``u_i sin(theta_i)``, ``u_i cos(theta_i)`` over one half wave."""
    sb = 0.0
    sa = 0.0
    for j in range(n_phase):
        d = (j + 0.5) / n_phase
        x = 0.0  # first sample after a zero crossing: the clip has reset the state
        i = 0
        th = d * wT
        while th < np.pi:
            e = np.sin(th)
            sb += x * e
            sa += x * np.cos(th)
            en = np.sin((d + i + 1) * wT)
            v = x + whT * e  # integrate with the old input, then project on the new sector
            x = min(max(v, min(0.0, k * en)), max(0.0, k * en))
            i += 1
            th = (d + i) * wT
    return sb / n_phase, sa / n_phase


def _sampled_kernel():
    from numba import njit

    return njit(cache=True)(_sampled_sums)  # module-level function, so the cache hits


_KERNEL = None


def sampled_df(k_h: float, omega_h: float, omega: Any, sample_rate_hz: float, *,
               n_phase: int | None = None) -> np.ndarray:
    """First-harmonic DF of the sampled HIGS ``x_{k+1} = clip(x_k + T omega_h e_k, 0, k_h e_{k+1})``.

    The output sample ``u_k = x_k`` is taken at the input's sample time (no hold, no delay: those
    belong to the loop). Each half wave of ``e`` restarts from ``x = 0``, so its response depends only
    on where the first sample falls after the zero crossing; averaging over that offset (``n_phase``
    midpoints) gives the long-run first harmonic for a frequency not commensurate with the sample
    rate. Frequencies at or above Nyquist give NaN. The offset average is a midpoint rule with
    ``n_phase`` points; by default 512 at few samples per period, down to 16 at many (its error,
    about 0.1/(samples per period * n_phase^2), stays below 1e-7 relative).
    """
    global _KERNEL
    _check(k_h, omega_h)
    if not (np.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise ArgumentError("sample_rate_hz", "expected a rate > 0 (Hz)")
    if _KERNEL is None:
        _KERNEL = _sampled_kernel()
    T = 1.0 / sample_rate_hz
    w = np.asarray(omega, dtype=float)
    out = np.full(w.shape, np.nan, dtype=complex)
    _check_sampled_cost(w, T, n_phase)
    for idx, wi in np.ndenumerate(w):
        wT = wi * T
        if wi <= 0 or wT >= np.pi:
            continue
        spp = 2 * np.pi / wT
        J = n_phase or int(np.clip(2 ** np.ceil(np.log2(8192 / spp)), 16, 512))
        sb, sa = _KERNEL(float(k_h), float(omega_h * T), float(wT), int(J))
        out[idx] = (2 * wT / np.pi) * (sb + 1j * sa)
    return out


MAX_SAMPLED_STEPS = 2e9  # kernel steps per call (about 1-3 ns each compiled: seconds, not hours)


def _check_sampled_cost(w: np.ndarray, T: float, n_phase: int | None) -> None:
    """Refuse before running when the kernel would take more than MAX_SAMPLED_STEPS steps
    (half a period of samples times the offset points, per frequency below Nyquist)."""
    wT = w.ravel() * T
    ok = (wT > 0) & (wT < np.pi)
    if not np.any(ok):
        return
    spp = 2 * np.pi / wT[ok]
    J = np.full(spp.shape, float(n_phase)) if n_phase else np.clip(2 ** np.ceil(np.log2(8192 / spp)), 16, 512)
    steps = float(np.sum(J * (spp / 2 + 1)))
    if not steps <= MAX_SAMPLED_STEPS:
        lowest = float(np.min(w.ravel()[ok]))
        raise ArgumentError("sample_rate_hz", f"{1 / T:g} Hz at {lowest:g} rad/s is {float(np.max(spp)):.3g} samples "
                            f"per period ({steps:.3g} kernel steps over the grid); at most {MAX_SAMPLED_STEPS:.0e} "
                            "expected: lower the sample rate or raise the lowest frequency")


# ------------------------------------------------------------------ `higs df` core
@dataclass(frozen=True, repr=False)
class DfResult(Display):
    """Describing-function table for one HIGS (``higs df``)."""

    k_h: float
    omega_h: float
    frequency_rad_s: np.ndarray
    first: np.ndarray
    harmonics: dict[int, np.ndarray] = field(default_factory=dict)
    sampled: np.ndarray | None = None
    sample_rate_hz: float | None = None

    def to_dict(self) -> dict[str, Any]:
        def arrays(h: np.ndarray) -> dict[str, Any]:
            return {"re": h.real, "im": h.imag, "magnitude": np.abs(h), "phase_deg": np.degrees(np.angle(h))}

        d: dict[str, Any] = {"k_h": self.k_h, "omega_h": self.omega_h,
                             "frequency_rad_s": self.frequency_rad_s,
                             "frequency_hz": self.frequency_rad_s / (2 * np.pi),
                             "ratio_kh_w_over_omega_h": self.k_h * self.frequency_rad_s / self.omega_h
                             if self.omega_h > 0 else None}
        d.update(arrays(self.first))
        if self.harmonics:
            d["harmonics"] = {str(n): {**arrays(h), "ratio_to_first": np.abs(h) / np.abs(self.first)}
                              for n, h in self.harmonics.items()}
        if self.sampled is not None:
            d["sampled"] = {"sample_rate_hz": self.sample_rate_hz, **arrays(self.sampled),
                            "relative_difference": np.abs(self.sampled - self.first) / np.abs(self.first)}
        return d


def df_table(k_h: float, omega_h: float, omega: Any, harmonics: tuple[int, ...] = (),
             sample_rate_hz: float | None = None) -> DfResult:
    """Everything ``higs df`` shows: first harmonic, optional higher harmonics and sampled DF."""
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    first = describing_function(k_h, omega_h, w)
    harm = {int(n): hosidf(k_h, omega_h, w, int(n)) for n in harmonics if int(n) != 1}
    samp = sampled_df(k_h, omega_h, w, sample_rate_hz) if sample_rate_hz else None
    return DfResult(float(k_h), float(omega_h), w, first, harm, samp, sample_rate_hz)
