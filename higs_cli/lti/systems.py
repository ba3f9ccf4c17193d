"""LTI systems as data: a state-space realization and measured frequency-response data.

Frozen dataclasses with validated fields and array equality; the algorithms on them are the rest of
:mod:`higs_cli.lti`, and :class:`higs_cli.plant.Plant` holds them (re-exported there as
``higs_cli.plant.StateSpace`` / ``FrequencyData``).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from higs_cli.display import Display


def _equal(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.shape == b.shape \
            and bool(np.array_equal(a, b))
    return bool(a == b)


class ArrayEquality:
    """``==`` field by field, arrays compared by shape and values (no hash: the arrays can change)."""

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(_equal(getattr(self, f.name), getattr(other, f.name)) for f in fields(self))  # type: ignore[arg-type]

    __hash__ = None  # type: ignore[assignment]


def _matrix(value: Any, name: str, allow_complex: bool = False) -> np.ndarray:
    arr = np.asarray(value)
    if arr.ndim == 0 and arr.size == 1:
        arr = arr.reshape(1, 1)
    if arr.ndim != 2:
        from higs_cli.errors import ArgumentError

        raise ArgumentError(name, f"expected a 2-D matrix, got an array of shape {arr.shape}")
    if not allow_complex and np.iscomplexobj(arr):
        from higs_cli.errors import ArgumentError

        raise ArgumentError(name, "expected real entries")
    return arr if arr.dtype == np.float64 else arr.astype(float)


@dataclass(frozen=True, eq=False, repr=False)
class StateSpace(ArrayEquality, Display):
    """A continuous-time realization ``(A, B, C, D)``: ``G(s) = C (sI - A)^-1 B + D``.

    Parameters
    ----------
    A, B, C : array_like
        ``n x n``, ``n x m`` and ``p x n`` real matrices (scalars count as 1 x 1).
    D : array_like, optional
        ``p x m`` feedthrough; zeros when omitted.

    Raises
    ------
    ArgumentError
        When a matrix is not 2-D, not real, or its size does not fit the others (names it).

    Examples
    --------
    >>> from higs_cli import StateSpace
    >>> ss = StateSpace([[0, 1], [-4, -0.4]], [[0], [1]], [[1, 0]])
    >>> ss.n_states, ss.n_inputs, ss.n_outputs, ss.D.tolist()
    (2, 1, 1, [[0.0]])
    >>> StateSpace([[0, 1], [-4, -0.4]], [[0], [1], [2]], [[1, 0]])
    Traceback (most recent call last):
    ...
    higs_cli.errors.ArgumentError: argument B: expected 2 rows (one per state), got 3
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray | None = None

    def __post_init__(self) -> None:
        from higs_cli.errors import ArgumentError

        A, B, C = (_matrix(getattr(self, k), k) for k in ("A", "B", "C"))
        n = A.shape[0]
        if A.shape != (n, n):
            raise ArgumentError("A", f"expected a square matrix, got {A.shape[0]}x{A.shape[1]}")
        if B.shape[0] != n:
            raise ArgumentError("B", f"expected {n} rows (one per state), got {B.shape[0]}")
        if C.shape[1] != n:
            raise ArgumentError("C", f"expected {n} columns (one per state), got {C.shape[1]}")
        D = np.zeros((C.shape[0], B.shape[1])) if self.D is None else _matrix(self.D, "D")
        if D.shape != (C.shape[0], B.shape[1]):
            raise ArgumentError("D", f"expected {C.shape[0]}x{B.shape[1]} (outputs x inputs), got "
                                f"{D.shape[0]}x{D.shape[1]}")
        for key, arr in (("A", A), ("B", B), ("C", C), ("D", D)):
            object.__setattr__(self, key, arr)

    def _summary(self) -> dict[str, Any]:
        return {"n_states": self.n_states, "n_inputs": self.n_inputs, "n_outputs": self.n_outputs,
                "feedthrough": bool(np.any(self.D))}

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    def to_dict(self) -> dict[str, Any]:
        return {"A": self.A, "B": self.B, "C": self.C, "D": self.D}


@dataclass(frozen=True, eq=False)
class FrequencyData(ArrayEquality):
    """Measured frequency response: ``response[k]`` is ``G(j omega_rad_s[k])`` (p x m).

    Parameters
    ----------
    omega_rad_s : numpy.ndarray
        Positive, strictly increasing frequencies (rad/s), shape (nf,).
    response : numpy.ndarray
        Complex responses, shape (nf, p, m).
    source : str
        Where the data came from (a file name).
    """

    omega_rad_s: np.ndarray
    response: np.ndarray
    source: str = ""

    @property
    def shape(self) -> tuple[int, int]:
        return self.response.shape[1], self.response.shape[2]

    def to_dict(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "points": int(self.omega_rad_s.size),
            "omega_min_rad_s": float(self.omega_rad_s[0]),
            "omega_max_rad_s": float(self.omega_rad_s[-1]),
        }

