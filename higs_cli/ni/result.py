"""Result types of ``higs certify``: frozen dataclasses, JSON-ready through ``to_dict``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from higs_cli.display import Display
from higs_cli.plant import StateSpace
from higs_cli.verdicts import Verdict


@dataclass(frozen=True)
class Check:
    """One pass/fail check with the number that decided it."""

    name: str
    passed: bool
    value: Any = None
    detail: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "passed": bool(self.passed), "value": self.value, "detail": self.detail}


@dataclass(frozen=True)
class ViolationBand:
    """A frequency band where lambda_min(j(G(jw) - G(jw)^*)) < 0.

    ``hi_rad_s = None`` means the band extends to infinity; ``lo_rad_s = 0`` that it starts at DC.
    ``worst`` is the most negative eigenvalue found in the band, at ``at_rad_s``. An edge that the
    data's round-off decides (the sign next to the band is within the round-off radius) is ``None``
    with ``edge_limited_by_roundoff = True``, and ``lo_bound_rad_s`` / ``hi_bound_rad_s`` give the
    nearest frequency where the sign is decided again.
    """

    lo_rad_s: float | None
    hi_rad_s: float | None
    worst: float
    at_rad_s: float
    cause: str
    source: str = "model"  # "model" or "frd" (measured band only)
    edge_limited_by_roundoff: bool = False
    lo_bound_rad_s: float | None = None
    hi_bound_rad_s: float | None = None
    # why an edge is undecided: the stretch next to the band where |lambda_min| is within its radius
    roundoff_note: str = ""

    @property
    def lo_outer(self) -> float:
        """The lower edge, or (round-off decides it) the farthest it can be: for plotting and gains."""
        return float(self.lo_rad_s if self.lo_rad_s is not None else (self.lo_bound_rad_s or 0.0))

    @property
    def hi_outer(self) -> float | None:
        return self.hi_rad_s if self.hi_rad_s is not None else self.hi_bound_rad_s

    def edge_text(self, which: str) -> str:
        """'0', 'inf', a 7-digit number, or 'round-off (< 123.4)' / 'round-off (> 5.6)'.

        Seven significant digits everywhere a band edge is shown (the root finder refines crossings
        to better than 9; the JSON keeps every digit).
        """
        v = self.lo_rad_s if which == "lo" else self.hi_rad_s
        if v is not None:
            return f"{v:.7g}"
        bound = self.lo_bound_rad_s if which == "lo" else self.hi_bound_rad_s
        if self.edge_limited_by_roundoff and (bound is not None or which == "lo"):
            return f"round-off ({'>' if which == 'lo' else '<'} {bound or 0.0:.4g})"
        if which == "hi" and self.edge_limited_by_roundoff and "upper edge" in self.roundoff_note:
            # undecided above the band with no decided point later: not a band to infinity
            return "round-off (no decided point above)"
        return "inf" if which == "hi" else "0"

    def to_dict(self) -> dict[str, Any]:
        return {"lo_rad_s": self.lo_rad_s, "hi_rad_s": self.hi_rad_s, "worst": self.worst,
                "at_rad_s": self.at_rad_s, "cause": self.cause, "source": self.source,
                "edge_limited_by_roundoff": self.edge_limited_by_roundoff,
                "lo_bound_rad_s": self.lo_bound_rad_s, "hi_bound_rad_s": self.hi_bound_rad_s,
                "roundoff_note": self.roundoff_note}


@dataclass(frozen=True)
class Certificate:
    """NI-lemma certificate: Y = Y^T > 0, A Y + Y A^T <= 0, B + A Y C^T = 0 (original coordinates).

    Residuals are computed independently of the solver from the returned Y:
    ``min_eig_Y`` / ``max_eig_Y``, ``max_eig_lyap`` (largest eigenvalue of A Y + Y A^T, should be
    <= 0; ``lyap_scale`` = ||A|| ||Y|| is its natural size) and ``rel_residual`` =
    ||B + A Y C^T|| / ||B||. ``form`` is "xiong" (det A != 0) or "generalized" (P >= 0 form of
    Mabrok et al. 2014 for poles at the origin; then ``Y`` holds P).
    """

    Y: np.ndarray
    min_eig_Y: float
    max_eig_Y: float
    max_eig_lyap: float
    lyap_scale: float
    rel_residual: float
    verified: bool
    solver_status: str
    form: str = "xiong"
    coordinates: str = "modal"
    solve_time_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"form": self.form, "Y": self.Y, "min_eig_Y": self.min_eig_Y, "max_eig_Y": self.max_eig_Y,
                "max_eig_lyap": self.max_eig_lyap, "lyap_scale": self.lyap_scale,
                "rel_residual": self.rel_residual, "verified": self.verified,
                "solver_status": self.solver_status, "coordinates": self.coordinates,
                "solve_time_s": self.solve_time_s}


@dataclass(frozen=True, repr=False)
class CertifyResult(Display):
    """Everything ``higs certify`` found out about one plant (``to_dict()`` gives it as JSON data).

    Attributes
    ----------
    verdict : Verdict
        ``strictly_ni``, ``ni``, ``ni_within_precision``, ``undecided`` or ``not_ni``.
    headline, summary : str
        The verdict in one line, and with its reasons.
    checks : tuple of Check
        Every pass/fail check with the number that decided it.
    violation_bands : tuple of ViolationBand
        Frequency bands where ``j(G - G^*)`` has a negative eigenvalue, with the worst value.
    certificate : Certificate or None
        The NI-lemma certificate ``Y``, with residuals computed independently of the solver.
    dc_gain : numpy.ndarray or None
        ``G(0)``.
    nearby, nearby_certificate, nearby_distance
        With a stated precision: the NI plant found inside the precision box, and how far it is.
    """

    plant: str
    shape: tuple[int, int]
    verdict: Verdict
    summary: str
    checks: tuple[Check, ...]
    violation_bands: tuple[ViolationBand, ...]
    dc_gain: np.ndarray | None
    certificate: Certificate | None
    crossings_rad_s: tuple[float, ...] = ()
    nearby: StateSpace | None = None
    nearby_certificate: Certificate | None = None
    nearby_distance: float | None = None  # max |delta| / precision over the perturbed entries
    nearby_detail: str = ""
    frd: dict[str, Any] | None = None
    notes: tuple[str, ...] = ()
    timings_s: dict[str, float] = field(default_factory=dict)
    source_file: str = ""
    headline: str = ""  # the verdict in one line of plain words
    pole_clusters: tuple = ()  # higs_cli.ni.poles.PoleCluster near the origin or the imaginary axis
    undecided: tuple[str, ...] = ()  # why the data cannot decide (verdict undecided), else empty
    ni_definition: str = ""  # which NI definition the verdict is for

    def check(self, name: str) -> Check | None:
        for c in self.checks:
            if c.name == name:
                return c
        return None

    def to_dict(self) -> dict[str, Any]:
        return {
            "plant": self.plant, "source_file": self.source_file, "shape": list(self.shape),
            "verdict": str(self.verdict), "headline": self.headline, "summary": self.summary,
            "checks": [c.to_dict() for c in self.checks],
            "violation_bands": [b.to_dict() for b in self.violation_bands],
            "crossings_rad_s": list(self.crossings_rad_s),
            "dc_gain": self.dc_gain,
            "certificate": self.certificate.to_dict() if self.certificate is not None else None,
            "nearby": None if self.nearby is None else {
                "distance_in_precision_units": self.nearby_distance, "detail": self.nearby_detail,
                "state_space": self.nearby.to_dict(),
                "certificate": self.nearby_certificate.to_dict() if self.nearby_certificate else None},
            "frd": self.frd, "notes": list(self.notes), "timings_s": dict(self.timings_s),
            "pole_clusters": [c.to_dict() for c in self.pole_clusters],
            "undecided": list(self.undecided), "ni_definition": self.ni_definition,
        }


def true_runs(mask) -> list[tuple[int, int]]:
    """Index ranges ``(i, j)`` (inclusive) of the maximal runs of True in a boolean sequence."""
    runs, i, K = [], 0, len(mask)
    while i < K:
        if not mask[i]:
            i += 1
            continue
        j = i
        while j + 1 < K and mask[j + 1]:
            j += 1
        runs.append((i, j))
        i = j + 1
    return runs
