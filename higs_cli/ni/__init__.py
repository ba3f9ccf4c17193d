"""Negative-imaginary certification: ``certify(plant) -> CertifyResult``.

Modules: :mod:`.poles` (pole clusters with round-off radii), :mod:`.stability` (axis and origin
poles, hidden modes), :mod:`.checks` (structural tests), :mod:`.bands` (exact sign changes of j(G - G*)),
:mod:`.lmi` (NI-lemma certificate), :mod:`.precision` (NI plant inside the precision box),
:mod:`.frd` (measured data), :mod:`.core` (the verdict).
"""

from higs_cli.ni.core import certify, certify_ss
from higs_cli.ni.result import Certificate, CertifyResult, Check, ViolationBand

__all__ = ["certify", "certify_ss", "CertifyResult", "Certificate", "Check", "ViolationBand"]
