"""Plant models: frozen dataclasses for state-space and frequency-response plants.

Pure data and small pure helpers; file loading lives in :mod:`higs_cli.io.files`. The LTI parts
(:class:`StateSpace`, :class:`FrequencyData`) are defined in :mod:`higs_cli.lti.systems`, next to
the algorithms on them, and are importable from here as before.
Sign convention everywhere: ``y = G(s) u`` with ``G(s) = C (sI - A)^-1 B + D`` and the
HIGS applied in *positive* feedback, ``u = HIGS(y)``, as in the NI literature.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from higs_cli.display import Display
from higs_cli.lti.systems import ArrayEquality, FrequencyData, StateSpace  # the plant's parts, with the LTI algorithms


@dataclass(frozen=True, eq=False)
class Precision(ArrayEquality):
    """Entrywise uncertainty (absolute, >= 0) of each state-space matrix.

    ``mode`` is ``"auto"`` (half a unit in the last printed decimal of each entry) or
    ``"uniform"`` (one number for every entry).
    """

    dA: np.ndarray
    dB: np.ndarray
    dC: np.ndarray
    dD: np.ndarray
    mode: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "max_abs": float(max(np.max(d, initial=0.0) for d in (self.dA, self.dB, self.dC, self.dD))),
        }


@dataclass(frozen=True)
class Implementation:
    """The device's digital controller: sample rate, computation delay, actuator limit.

    Parameters
    ----------
    sample_rate_hz : float, optional
        The controller's sample rate (the discrete engine needs one).
    delay_samples : int, optional
        Computation delay in samples (None: not set here; merging keeps the other value).
    output_limit : tuple of float, optional
        Actuator saturation per channel, plant input units.
    """

    sample_rate_hz: float | None = None
    delay_samples: int | None = None  # None = not set here (merging keeps the other value)
    output_limit: tuple[float, ...] | None = None  # per channel, plant input units

    @property
    def delay(self) -> int:
        """The computation delay in samples (0 when not set).

        Examples
        --------
        >>> from higs_cli import Implementation
        >>> Implementation().delay, Implementation(delay_samples=2).delay
        (0, 2)
        """
        return int(self.delay_samples or 0)

    def merged(self, override: "Implementation | None") -> "Implementation":
        """This implementation with the fields that ``override`` sets replacing ours.

        Examples
        --------
        A controller file's block over the plant's (what ``higs simulate`` runs):

        >>> from higs_cli import Implementation
        >>> plant_side = Implementation(sample_rate_hz=80e3, delay_samples=0)
        >>> plant_side.merged(Implementation(delay_samples=1))
        Implementation(sample_rate_hz=80000.0, delay_samples=1, output_limit=None)
        """
        if override is None:
            return self
        return Implementation(
            sample_rate_hz=override.sample_rate_hz if override.sample_rate_hz is not None else self.sample_rate_hz,
            delay_samples=override.delay_samples if override.delay_samples is not None else self.delay_samples,
            output_limit=override.output_limit if override.output_limit is not None else self.output_limit,
        )


@dataclass(frozen=True, repr=False)
class Plant(Display):
    """A plant: a state-space model, measured frequency-response data, or both.

    Build one from a plant file (:func:`higs_cli.load_plant`), from matrices (:meth:`from_matrices`),
    from a python-control system (:meth:`from_control`) or a scipy.signal LTI object
    (:meth:`from_scipy`). ``==`` compares every field, arrays by value.

    Parameters
    ----------
    name : str
        The plant's name.
    ss : StateSpace, optional
        The model.
    frd : FrequencyData, optional
        Measured frequency-response data (with or without a model).
    precision : Precision, optional
        Entrywise uncertainty of the model's matrices (``certify`` then searches the box).
    description, inputs, outputs, implementation, expect, source_file
        Free text, channel names, the device's digital controller, a batch expectation, the file.
    notes : tuple of str
        What reading the file did to the model (e.g. a descriptor matrix E applied); reported
        with the results.
    """

    name: str
    ss: StateSpace | None = None
    frd: FrequencyData | None = None
    precision: Precision | None = None
    description: str = ""
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    implementation: Implementation = field(default_factory=Implementation)
    expect: dict[str, Any] = field(default_factory=dict)
    source_file: str = ""
    notes: tuple[str, ...] = ()

    __hash__ = None  # type: ignore[assignment]  # fields hold arrays and dicts

    @classmethod
    def from_matrices(cls, A: Any, B: Any, C: Any, D: Any = None, *, name: str = "plant", **extra: Any) -> "Plant":
        """A plant from its state-space matrices.

        Parameters
        ----------
        A, B, C : array_like
            ``n x n``, ``n x m`` and ``p x n`` real matrices of ``G(s) = C (sI - A)^-1 B + D``.
        D : array_like, optional
            ``p x m`` feedthrough; zeros when omitted.
        name : str
            The plant's name (shown in results and reports).
        **extra
            Other :class:`Plant` fields: ``description``, ``inputs``, ``outputs``,
            ``implementation`` (e.g. ``Implementation(sample_rate_hz=80e3)``), ``precision``.

        Returns
        -------
        Plant
            The plant, with ``ss`` set.

        Examples
        --------
        A mass on a spring and damper, force in, position out (collocated): strictly NI.

        >>> import higs_cli
        >>> p = higs_cli.Plant.from_matrices([[0, 1], [-4, -0.4]], [[0], [1]], [[1, 0]], name="osc")
        >>> p.name, p.ss.n_states, p.frd is None
        ('osc', 2, True)
        >>> print(higs_cli.certify(p).verdict)
        strictly_ni
        >>> p == higs_cli.Plant.from_matrices([[0, 1], [-4, -0.4]], [[0], [1]], [[1, 0]], name="osc")
        True
        """
        return cls(name=name, ss=StateSpace(A, B, C, D), **extra)

    @classmethod
    def from_control(cls, sys: Any, *, name: str = "plant", **extra: Any) -> "Plant":
        """A plant from a python-control system (``pip install higs[control]``).

        Parameters
        ----------
        sys : control.StateSpace, control.TransferFunction or control.FrequencyResponseData
            A continuous-time system. A transfer function becomes a minimal state-space
            realization; frequency-response data become measured data (``frd``).
        name : str
            The plant's name.
        **extra
            Other :class:`Plant` fields, as in :meth:`from_matrices`.

        Returns
        -------
        Plant
            The plant, with ``ss`` (state space, transfer function) or ``frd`` set.
        """
        from higs_cli.lti.convert import from_control

        model = from_control(sys)
        key = "frd" if isinstance(model, FrequencyData) else "ss"
        return cls(name=name, **{key: model}, **extra)

    @classmethod
    def from_scipy(cls, lti: Any, *, name: str = "plant", **extra: Any) -> "Plant":
        """A plant from a continuous-time ``scipy.signal`` LTI object.

        Parameters
        ----------
        lti : scipy.signal.lti, StateSpace, TransferFunction or ZerosPolesGain
            The system; transfer functions and zero-pole-gain forms become a minimal realization.
        name : str
            The plant's name.
        **extra
            Other :class:`Plant` fields, as in :meth:`from_matrices`.

        Returns
        -------
        Plant
            The plant, with ``ss`` set.
        """
        from higs_cli.lti.convert import from_scipy

        return cls(name=name, ss=from_scipy(lti), **extra)

    @property
    def shape(self) -> tuple[int, int]:
        """(outputs, inputs)."""
        if self.ss is not None:
            return self.ss.n_outputs, self.ss.n_inputs
        assert self.frd is not None
        return self.frd.shape

    @property
    def is_square(self) -> bool:
        p, m = self.shape
        return p == m

    def output_names(self) -> tuple[str, ...]:
        return self.outputs or tuple(f"y{i + 1}" for i in range(self.shape[0]))

    def input_names(self) -> tuple[str, ...]:
        return self.inputs or tuple(f"u{i + 1}" for i in range(self.shape[1]))

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "source_file": self.source_file,
            "shape": list(self.shape),
            "n_states": self.ss.n_states if self.ss is not None else None,
            "has_frd": self.frd is not None,
            "precision": self.precision.to_dict() if self.precision is not None else None,
            "inputs": list(self.input_names()),
            "outputs": list(self.output_names()),
            "notes": list(self.notes),
        }
