"""Models from other forms: transfer functions, zero-pole-gain, python-control and scipy.signal.

Transfer-function matrices are realized entry by entry (controllable canonical form, diagonally
balanced), stacked, and reduced to a minimal realization by orthogonal Krylov projections, so that
poles shared by several entries appear once. Errors are :class:`~higs_cli.errors.ArgumentError` naming
the argument or entry (``num[1][0]``); the file loaders prefix the file and field.

Transfer-function coefficients of high-order, lightly damped plants are badly conditioned (the
coefficients span many decades); a state-space model is the better input when one exists.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from higs_cli.errors import ArgumentError
from higs_cli.lti.systems import FrequencyData, StateSpace

MAX_ORDER = 2000
MAX_PORTS = 64
MINREAL_RTOL = 1e-9
# Companion forms of lightly damped plants are badly scaled, so a shared pole may look new at
# rtol 1e-9: tf_to_ss tries these, coarsest first, and keeps the first reduction whose frequency
# response matches the unreduced one to CHECK_RTOL on a grid around every pole.
RTOL_LADDER = (1e-6, 1e-7, 1e-8, 1e-9, 1e-10)
CHECK_RTOL = 1e-8


# ---------------------------------------------------------------- minimal realization
def _krylov_basis(A: np.ndarray, B: np.ndarray, rtol: float) -> np.ndarray:
    """Orthonormal basis of the reachable subspace span[B, AB, A^2 B, ...]."""
    from scipy.linalg import svd

    n = A.shape[0]
    V = np.zeros((n, 0))
    X = B
    while V.shape[1] < n:
        size = np.linalg.norm(X, 2) if X.size else 0.0
        for _ in range(2):  # twice: classical Gram-Schmidt loses orthogonality once
            X = X - V @ (V.T @ X)
        if size == 0.0 or X.size == 0:
            break
        U, s, _ = svd(X, full_matrices=False)
        r = int(np.sum(s > rtol * size))
        if r == 0:
            break
        new = U[:, :r]
        V = np.hstack([V, new])
        X = A @ new
    return V[:, :n]


def minreal(ss: StateSpace, rtol: float = MINREAL_RTOL) -> StateSpace:
    """A minimal realization of ``ss``: its controllable, then observable part.

    Parameters
    ----------
    ss : StateSpace
        Any realization.
    rtol : float
        A Krylov direction counts as new when its part orthogonal to the ones before is larger
        than ``rtol`` times its size.

    Returns
    -------
    StateSpace
        A realization with the same transfer function and no uncontrollable or unobservable state.
    """
    if ss.n_states == 0:
        return ss
    V = _krylov_basis(ss.A, ss.B, rtol)
    A, B, C = V.T @ ss.A @ V, V.T @ ss.B, ss.C @ V
    if A.shape[0] == 0:
        return StateSpace(A, B, C, ss.D)
    W = _krylov_basis(A.T, C.T, rtol)
    return StateSpace(W.T @ A @ W, W.T @ B, C @ W, ss.D)


# ---------------------------------------------------------------- transfer functions
def _coefficients(obj: Any, where: str) -> np.ndarray:
    if isinstance(obj, bool) or (isinstance(obj, (list, tuple)) and any(isinstance(v, bool) for v in obj)):
        raise ArgumentError(where, "expected numbers, got a boolean")
    try:
        arr = np.atleast_1d(np.asarray(obj))
        arr = arr if np.iscomplexobj(arr) else arr.astype(float)
    except (TypeError, ValueError):
        raise ArgumentError(where, "expected a list of numbers (polynomial coefficients, highest power first)") from None
    if arr.ndim != 1 or arr.size == 0:
        raise ArgumentError(where, "expected a list of polynomial coefficients (highest power first)")
    if np.iscomplexobj(arr) or not np.all(np.isfinite(arr)):
        raise ArgumentError(where, "expected finite real coefficients")
    nz = np.flatnonzero(arr)
    return arr[nz[0]:].astype(float) if nz.size else np.zeros(1)


def _grid(obj: Any, where: str) -> list[list[Any]]:
    """A p x m nested list of entries; a flat list of numbers is one SISO entry."""
    if isinstance(obj, np.ndarray) and obj.ndim == 1:
        return [[obj]]
    if not isinstance(obj, (list, tuple, np.ndarray)) or len(obj) == 0:
        raise ArgumentError(where, "expected coefficients, or one list of entries per output")
    if all(np.isscalar(v) for v in obj):
        return [[list(obj)]]
    if not all(isinstance(r, (list, tuple, np.ndarray)) for r in obj):
        raise ArgumentError(where, "expected one list of entries per output (or one flat list for SISO)")
    rows = [list(r) for r in obj]
    if len(rows) > MAX_PORTS or any(len(r) != len(rows[0]) or not 1 <= len(r) <= MAX_PORTS for r in rows):
        raise ArgumentError(where, f"expected {len(rows)} rows of the same length (1 to {MAX_PORTS} entries)")
    return rows


def _siso_ss(num: np.ndarray, den: np.ndarray, where: str) -> tuple[np.ndarray, ...]:
    from scipy.signal import tf2ss

    if not np.any(den):
        raise ArgumentError(f"den{where}", "the denominator is zero")
    if num.size > den.size:
        raise ArgumentError(f"num{where}", f"improper entry: numerator degree {num.size - 1} > denominator "
                            f"degree {den.size - 1} (a HIGS plant needs a proper transfer function)")
    if not np.any(num):
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1))
    if den.size == 1:  # a constant entry
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[num[0] / den[0]]])
    return tf2ss(num / den[0], den / den[0])


def tf_to_ss(num: Any, den: Any) -> StateSpace:
    """A minimal state-space realization of a transfer-function matrix.

    Parameters
    ----------
    num, den : nested lists
        ``num[i][j]`` and ``den[i][j]``: coefficients (highest power first) of entry ``(i, j)``
        (output ``i``, input ``j``); for a SISO plant one flat list each.

    Returns
    -------
    StateSpace
        A minimal realization (shared poles appear once).

    Raises
    ------
    ArgumentError
        Naming the entry (``num[0][1]``) that is improper, empty or not numeric.
    """
    N, Dn = _grid(num, "num"), _grid(den, "den")
    p, m = len(N), len(N[0])
    if (len(Dn), len(Dn[0])) != (p, m):
        raise ArgumentError("den", f"expected {p}x{m} entries like num, got {len(Dn)}x{len(Dn[0])}")
    blocks = []
    order = 0
    for i in range(p):
        for j in range(m):
            where = f"[{i}][{j}]" if (p, m) != (1, 1) else ""
            nu = _coefficients(N[i][j], f"num{where}")
            de = _coefficients(Dn[i][j], f"den{where}")
            order += de.size - 1
            if order > MAX_ORDER:
                raise ArgumentError("den", f"total order above {MAX_ORDER}")
            blocks.append((i, j, *_siso_ss(nu, de, where)))
    return _checked_minreal(_stack(blocks, p, m))


def _checked_minreal(full: StateSpace) -> StateSpace:
    """The smallest reduction of ``full`` (over RTOL_LADDER) with the same frequency response."""
    from higs_cli.lti import freqresp

    if full.n_states == 0:
        return full
    mags = np.abs(np.linalg.eigvals(full.A))
    lo, hi = max(float(np.min(mags, initial=1.0)), 1e-6), max(float(np.max(mags, initial=1.0)), 1e-6)
    omega = np.concatenate([np.geomspace(lo / 10, hi * 10, 200), mags[mags > 0] * (1 + 1e-3)])
    ref = freqresp(full, omega)
    scale = np.max(np.abs(ref), axis=(1, 2), keepdims=True) + 1e-300
    for rtol in RTOL_LADDER:
        red = minreal(full, rtol)
        if np.max(np.abs(freqresp(red, omega) - ref) / scale) <= CHECK_RTOL:
            return _keep_zero_cb(full, red)
    return _keep_zero_cb(full, minreal(full, RTOL_LADDER[-1] * 1e-3))


def _keep_zero_cb(full: StateSpace, red: StateSpace) -> StateSpace:
    """Relative degree >= 2 (``CB = 0`` exactly, as for force-in/position-out plants) survives the
    projection: coordinates where ``B`` has zero leading rows and ``C`` zero trailing columns.

    The projection leaves ``CB`` at round-off instead of 0, and the NI test reads the sign of
    ``CB + B^T C^T`` at high frequency; the entries set to zero here are round-off in exact terms.
    """
    if np.any(full.C @ full.B) or red.n_states == 0:
        return red
    U, s, _ = np.linalg.svd(red.B)
    r = int(np.sum(s > 1e-12 * (s[0] if s.size else 0.0)))
    if r == 0 or r == red.n_states:
        return red
    Q = np.hstack([U[:, r:], U[:, :r]])            # [complement of range(B), range(B)]
    A, B, C = Q.T @ red.A @ Q, Q.T @ red.B, red.C @ Q
    k = red.n_states - r
    if np.max(np.abs(C[:, k:]), initial=0.0) > 1e-9 * max(np.linalg.norm(C), 1e-300):
        return red                                  # C does not vanish on range(B): not round-off
    B[:k] = 0.0
    C[:, k:] = 0.0
    return StateSpace(A, B, C, red.D)


def _stack(blocks: list[tuple], p: int, m: int) -> StateSpace:
    """Block-diagonal stack of SISO entry realizations (each balanced first)."""
    from scipy.linalg import block_diag, matrix_balance

    As, Bs, Cs = [], [], []
    D = np.zeros((p, m))
    for i, j, A, B, C, Dij in blocks:
        D[i, j] += float(np.asarray(Dij).ravel()[0])
        if A.shape[0] == 0:
            continue
        _, (scale, _perm) = matrix_balance(A, permute=False, separate=True)
        As.append(A * (1.0 / scale)[:, None] * scale[None, :])
        Bi = np.zeros((A.shape[0], m))
        Bi[:, j] = B[:, 0] / scale
        Ci = np.zeros((p, A.shape[0]))
        Ci[i, :] = C[0, :] * scale
        Bs.append(Bi)
        Cs.append(Ci)
    if not As:
        return StateSpace(np.zeros((0, 0)), np.zeros((0, m)), np.zeros((p, 0)), D)
    return StateSpace(block_diag(*As), np.vstack(Bs), np.hstack(Cs), D)


def _roots(obj: Any, where: str) -> np.ndarray:
    items = list(obj) if isinstance(obj, (list, tuple, np.ndarray)) else [obj]
    out = []
    for k, v in enumerate(items):
        try:
            z = complex(v.replace(" ", "")) if isinstance(v, str) else complex(v)
        except (TypeError, ValueError):
            raise ArgumentError(f"{where}[{k}]", f"expected a number such as -1 or '-0.5+2j', got {v!r}") from None
        if not (np.isfinite(z.real) and np.isfinite(z.imag)):
            raise ArgumentError(f"{where}[{k}]", "expected a finite number")
        out.append(z)
    return np.asarray(out, dtype=complex)


def _real_poly(roots: np.ndarray, where: str) -> np.ndarray:
    c = np.poly(roots) if roots.size else np.ones(1)
    scale = max(1.0, float(np.max(np.abs(c))))
    if np.max(np.abs(np.imag(c))) > 1e-9 * scale:
        raise ArgumentError(where, "complex roots must come in conjugate pairs (the plant is real)")
    return np.real(c)


def zpk_to_ss(zeros: Any, poles: Any, gain: Any) -> StateSpace:
    """A minimal realization of a zero-pole-gain model.

    Parameters
    ----------
    zeros, poles : list
        SISO: a list of roots (numbers, or text like ``'-0.5+2j'``); MIMO: ``zeros[i][j]`` and
        ``poles[i][j]`` such lists for each entry.
    gain : float or nested list
        SISO: a number; MIMO: ``gain[i][j]``.

    Returns
    -------
    StateSpace
        A minimal realization.
    """
    if np.isscalar(gain):
        Z, P, K = [[zeros]], [[poles]], [[gain]]
    else:
        K = _grid(gain, "gain")
        Z, P = _grid(zeros, "zeros"), _grid(poles, "poles")
    p, m = len(K), len(K[0])
    for name, g in (("zeros", Z), ("poles", P)):
        if (len(g), len(g[0])) != (p, m):
            raise ArgumentError(name, f"expected {p}x{m} entries like gain")
    num = [[None] * m for _ in range(p)]
    den = [[None] * m for _ in range(p)]
    for i in range(p):
        for j in range(m):
            where = f"[{i}][{j}]" if (p, m) != (1, 1) else ""
            k = K[i][j]
            if isinstance(k, bool) or not isinstance(k, (int, float, np.floating, np.integer)) or not np.isfinite(k):
                raise ArgumentError(f"gain{where}", f"expected a finite real number, got {k!r}")
            num[i][j] = float(k) * _real_poly(_roots(Z[i][j], f"zeros{where}"), f"zeros{where}")
            den[i][j] = _real_poly(_roots(P[i][j], f"poles{where}"), f"poles{where}")
    return tf_to_ss(num, den)


# ---------------------------------------------------------------- other libraries
def _continuous(dt: Any, name: str) -> None:
    if dt is not None and dt != 0:
        raise ArgumentError(name, f"expected a continuous-time system, got a sampled one (dt = {dt})")


def from_control(sys: Any) -> StateSpace | FrequencyData:
    """A :class:`StateSpace` (or :class:`FrequencyData`) from a python-control system.

    Parameters
    ----------
    sys : control.StateSpace, control.TransferFunction or control.FrequencyResponseData
        Continuous time; a transfer function becomes a minimal realization.

    Returns
    -------
    StateSpace or FrequencyData
        ``FrequencyData`` for frequency-response data (``omega`` in rad/s), else a model.
    """
    try:
        import control
    except ImportError:
        raise ArgumentError("sys", "python-control is not installed (pip install higs[control])") from None
    if isinstance(sys, control.FrequencyResponseData):
        data = getattr(sys, "frdata", None)
        data = sys.fresp if data is None else data
        omega = np.asarray(sys.omega, dtype=float)
        resp = np.moveaxis(np.asarray(data, dtype=complex).reshape(sys.noutputs, sys.ninputs, -1), -1, 0)
        if omega.ndim != 1 or omega.size < 2 or not np.all(omega > 0) or not np.all(np.diff(omega) > 0):
            raise ArgumentError("sys.omega", "expected at least 2 positive, strictly increasing frequencies")
        if not np.all(np.isfinite(resp)):
            raise ArgumentError("sys", "the frequency response holds non-finite values")
        return FrequencyData(omega_rad_s=omega, response=resp, source="control.FrequencyResponseData")
    _continuous(getattr(sys, "dt", 0), "sys")
    if isinstance(sys, control.TransferFunction):
        num = getattr(sys, "num_list", None) or sys.num
        den = getattr(sys, "den_list", None) or sys.den
        return tf_to_ss([[np.asarray(c, float) for c in row] for row in num],
                        [[np.asarray(c, float) for c in row] for row in den])
    if isinstance(sys, control.StateSpace):
        return StateSpace(np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C), np.asarray(sys.D))
    raise ArgumentError("sys", f"expected control.StateSpace, TransferFunction or FrequencyResponseData, "
                        f"got {type(sys).__name__}")


def from_scipy(lti: Any) -> StateSpace:
    """A :class:`StateSpace` from a continuous-time ``scipy.signal`` LTI object.

    Parameters
    ----------
    lti : scipy.signal.lti, StateSpace, TransferFunction or ZerosPolesGain
        Continuous time (``dt`` None).

    Returns
    -------
    StateSpace
        The state-space form; transfer functions and zero-pole-gain forms become minimal.
    """
    from scipy import signal

    if isinstance(lti, signal.dlti):
        raise ArgumentError("lti", f"expected a continuous-time system, got a sampled one (dt = {lti.dt})")
    if not isinstance(lti, signal.lti):
        raise ArgumentError("lti", f"expected a scipy.signal lti object, got {type(lti).__name__}")
    if isinstance(lti, signal.StateSpace):
        return StateSpace(lti.A, lti.B, lti.C, lti.D)
    if isinstance(lti, signal.ZerosPolesGain):
        return zpk_to_ss(list(lti.zeros), list(lti.poles), float(lti.gain))
    num = np.atleast_2d(np.asarray(lti.num, dtype=float))  # scipy: one row per output, one input
    return tf_to_ss([[row] for row in num], [[np.asarray(lti.den, float)] for _ in num])
