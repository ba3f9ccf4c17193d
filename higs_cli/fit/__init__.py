"""Fitting NI state-space models to measured frequency-response data (``higs fit``).

Modules: :mod:`.vf` (relaxed vector fitting, common poles), :mod:`.modal` (NI by construction:
PSD residues), :mod:`.kyp` (general residues with the NI lemma imposed), :mod:`.select` (data
checks and the order rule), :mod:`.diagnostics` (misfit, bands where the data are not NI),
:mod:`.core` (``fit_frd``), :mod:`.result`.
"""

from higs_cli.fit.core import fit_frd
from higs_cli.fit.result import FitPole, FitResult

__all__ = ["fit_frd", "FitResult", "FitPole"]
