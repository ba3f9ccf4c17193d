"""HIGS controller parameters as frozen data (the controller-file format in core form).

Types
-----
``higs``          one SISO HIGS: ``k_h = (k,)``, ``omega_h = (w,)``.
``multi_higs``    one HIGS per channel: ``K_h = diag(k_h)``, ``Omega_h = diag(omega_h)``.
``cascade_higs``  SISO, two HIGS in series (``e2 = x1``, ``u = x2``): ``k_h = (k1, k2)``,
                  ``omega_h = (omega1, omega2)``; NNI when ``k2*omega1 <= k1*omega2``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from higs_cli.plant import Implementation

CONTROLLER_TYPES = ("higs", "multi_higs", "cascade_higs")


@dataclass(frozen=True)
class Controller:
    """A HIGS controller: its type, gains and integrator frequencies (the controller-file content).

    Parameters
    ----------
    type : str
        ``higs`` (SISO), ``multi_higs`` (one HIGS per channel) or ``cascade_higs`` (SISO, two in series).
    k_h : tuple of float
        Gains: one (``higs``), one per channel (``multi_higs``) or ``(k1, k2)`` (``cascade_higs``).
    omega_h : tuple of float
        Integrator frequencies in rad/s, like ``k_h``.
    implementation : Implementation, optional
        Sample rate, computation delay and output limit; overrides the plant's.
    name : str
        A label for reports.
    extra : dict
        Provenance written by ``higs design`` (the ``design:`` block of a controller file).
    source_file : str
        The controller file it was read from ('' when built in code); named in error messages,
        not compared by ``==``.

    Examples
    --------
    >>> from higs_cli import Controller
    >>> c = Controller("multi_higs", k_h=(0.5617, 0.6003), omega_h=(11516.0, 11560.0))
    >>> c.n_channels
    2
    >>> c.to_dict()
    {'type': 'multi_higs', 'k_h': [0.5617, 0.6003], 'omega_h': [11516.0, 11560.0]}
    """

    type: str
    k_h: tuple[float, ...]
    omega_h: tuple[float, ...]
    implementation: Implementation | None = None
    name: str = ""
    extra: dict[str, Any] = field(default_factory=dict)  # provenance written by `higs design`
    source_file: str = field(default="", compare=False)

    @property
    def n_channels(self) -> int:
        """Number of plant inputs/outputs the controller closes."""
        return len(self.k_h) if self.type == "multi_higs" else 1

    def cascade_violations(self) -> list[str]:
        """The cascade NNI condition(s) this controller violates (empty if none or not a cascade).

        Examples
        --------
        >>> from higs_cli import Controller
        >>> Controller("cascade_higs", k_h=(100.0, 5.0), omega_h=(30.0, 30.0)).cascade_violations()
        []
        >>> Controller("cascade_higs", k_h=(1.0, 2.0), omega_h=(30.0, 10.0)).cascade_violations()
        ['k2*omega1 <= k1*omega2 (got 60 > 10)']
        """
        if self.type != "cascade_higs":
            return []
        k1, k2 = self.k_h
        w1, w2 = self.omega_h
        if k2 * w1 > k1 * w2 * (1 + 1e-12):
            return [f"k2*omega1 <= k1*omega2 (got {k2 * w1:.6g} > {k1 * w2:.6g})"]
        return []

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"type": self.type, "k_h": list(self.k_h), "omega_h": list(self.omega_h)}
        if self.implementation is not None:
            imp = self.implementation
            d["implementation"] = {
                "sample_rate_hz": imp.sample_rate_hz,
                "delay_samples": imp.delay,
                "output_limit": list(imp.output_limit) if imp.output_limit is not None else None,
            }
        return d
