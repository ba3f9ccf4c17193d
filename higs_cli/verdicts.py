"""Every verdict and guarantee the tool states, spelled once, and which of them are positive.

The members are ``str`` enums: a member compares, hashes and formats as its value
(``Verdict.NI == "ni"``, ``f"{Verdict.NI}"`` is ``ni``), so JSON output and plant files
(``expect: {verdict: ni}``) keep their plain strings. No other module of the package spells these
values; ``tests/test_verdicts.py`` holds that. This module imports nothing of the package (it is at
the bottom of the layering, see ``tests/test_layering.py``).
"""

from __future__ import annotations

from enum import StrEnum


class _Word(StrEnum):
    """A member shown as its string everywhere, ``repr`` included (``res.verdict`` prints ``'ni'``)."""

    def __repr__(self) -> str:
        return repr(self.value)


class Verdict(_Word):
    """The verdict of ``higs certify`` on a plant (``CertifyResult.verdict``)."""

    STRICTLY_NI = "strictly_ni"
    NI = "ni"
    NI_WITHIN_PRECISION = "ni_within_precision"  # the printed model is not NI, a plant within its precision is
    UNDECIDED = "undecided"  # the data cannot decide at their own precision: nothing is certified
    NOT_NI = "not_ni"


class LoopVerdict(_Word):
    """The verdict of the loop certificate (``LoopCertificate.verdict``)."""

    CERTIFIED = "certified"
    CERTIFIED_ON_MEASURED_BAND = "certified_on_measured_band"  # FRD-only plant: the frequency condition on the data
    UNDECIDED = "undecided"  # holds in modal coordinates only: the re-check in the plant's coordinates failed
    NOT_CERTIFIED = "not_certified"


class FamilyVerdict(_Word):
    """The verdict on a family of plants (every member of an uncertain plant)."""

    CERTIFIED = "certified"
    CERTIFIED_ON_MEASURED_BAND = "certified_on_measured_band"  # FRD members: on their measured points only
    NOT_CERTIFIED = "not_certified"
    UNDECIDED = "undecided"


class Guarantee(_Word):
    """The stability statement a design carries (``DesignResult.guarantee``).

    A design that states two things joins their keys with :data:`GUARANTEE_JOIN`
    (``fitted_model+loop_discrete``); :func:`primary_guarantee` gives the first.
    """

    THEOREM = "theorem"  # K_h^-1 - G(0) > 0 on a certified NI plant
    NEARBY_PLANT = "nearby_plant"  # the theorem for the NI plant within the printed precision
    NONE = "none"  # forced design: no stability guarantee
    DATA_ONLY = "data_only"  # measured data alone: no theorem applies
    FITTED_MODEL = "fitted_model"  # the theorem for the fitted NI model, not for the measured device
    LOOP_CONTINUOUS = "loop_continuous"  # the loop certificate, continuous HIGS loop
    LOOP_DISCRETE = "loop_discrete"  # the loop certificate, sampled HIGS loop
    LOOP_CONTINUOUS_FIXED_OMEGA_H = "loop_continuous_fixed_omega_h"  # the fixed-omega_h certificate, delivered omega_h

    @classmethod
    def of_loop(cls, engine: str) -> "Guarantee":
        """The loop certificate's guarantee for ``engine`` (``continuous`` or ``discrete``)."""
        return cls(f"loop_{engine}")


GUARANTEE_JOIN = "+"


class GuaranteeKind(_Word):
    """What proves an entry of ``DesignResult.guarantees`` (strongest first in :data:`KIND_RANK`)."""

    LOOP_CERTIFICATE = "loop_certificate"  # the loop certificate of the delivered controller (every omega_h)
    LOOP_CERTIFICATE_FIXED_OMEGA_H = "loop_certificate_fixed_omega_h"  # the same, for the delivered omega_h only
    NI_THEOREM = "ni_theorem"  # K_h^-1 - G(0) > 0 on an NI plant
    DATA_ONLY = "data_only"  # measured data alone: a describing-function argument, no theorem
    NONE = "none"


class GuaranteeModel(_Word):
    """Which plant an entry of ``DesignResult.guarantees`` is for (:data:`MODEL_RANK`: the model as given first)."""

    AS_GIVEN = "as_given"  # the plant file's matrices as printed
    FITTED_MODEL = "fitted_model"  # a model fitted to measured data, not the device
    NEARBY_NI_PLANT = "nearby_ni_plant"  # an NI plant within the printed precision
    MEASURED_DATA = "measured_data"
    NONE = "none"


# the strongest guarantee first: by the model it covers, then by what proves it
KIND_RANK = {GuaranteeKind.LOOP_CERTIFICATE: 0, GuaranteeKind.NI_THEOREM: 1,
             GuaranteeKind.LOOP_CERTIFICATE_FIXED_OMEGA_H: 2, GuaranteeKind.DATA_ONLY: 3, GuaranteeKind.NONE: 4}
MODEL_RANK = {GuaranteeModel.AS_GIVEN: 0, GuaranteeModel.FITTED_MODEL: 1, GuaranteeModel.NEARBY_NI_PLANT: 2,
              GuaranteeModel.MEASURED_DATA: 3, GuaranteeModel.NONE: 4}


class PoleClass(_Word):
    """Where the data put a pole cluster (``PoleCluster.classification``), each within its round-off radius."""

    ORIGIN = "origin"
    IMAGINARY_AXIS = "imaginary_axis"
    DAMPED = "damped"
    UNSTABLE = "unstable"
    JORDAN_ON_AXIS = "jordan_on_axis"  # a non-semisimple pole on the axis (unstable)
    UNDECIDED = "undecided"  # the radius reaches the axis or other poles: the certify verdict is undecided

# The positive set: a command whose verdict is one of these exits 0, every other verdict exits 1
# (``higs certify``, ``higs fit``, ``higs certify --loop``, a batch row without ``expect``).
NI_VERDICTS = frozenset({Verdict.STRICTLY_NI, Verdict.NI})
POSITIVE = NI_VERDICTS | {LoopVerdict.CERTIFIED, FamilyVerdict.CERTIFIED}
# certify found no NI plant at all (neither the plant nor one within its precision): no NI-based design
NO_NI_PLANT = frozenset({Verdict.NOT_NI, Verdict.UNDECIDED})


def is_ni(verdict: str) -> bool:
    """True for a certify verdict that says the plant is NI (``strictly_ni`` or ``ni``)."""
    return verdict in NI_VERDICTS


def is_positive(verdict: str) -> bool:
    """True for a verdict in :data:`POSITIVE` (exit code 0)."""
    return verdict in POSITIVE


def join_guarantees(*keys: str) -> str:
    """One guarantee key that states each of ``keys``, in order."""
    return GUARANTEE_JOIN.join(str(k) for k in keys)


def primary_guarantee(key: str) -> str:
    """The first statement of a (possibly joined) guarantee key."""
    return str(key).split(GUARANTEE_JOIN)[0]
