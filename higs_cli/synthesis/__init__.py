"""``higs design``: K_h from the stability LMI, omega_h from a simulated sweep (docs/design.md).

The public function is :func:`higs_cli.design` (``higs_cli.api.design``); this package holds its
core: :func:`design_controller`, :class:`DesignOptions`, :class:`DesignResult`, :func:`solve_gains`,
:class:`LmiResult`, :func:`controller_yaml`.
"""

from higs_cli.synthesis.core import design_controller
from higs_cli.synthesis.lmi import LmiResult, solve_gains
from higs_cli.synthesis.options import DesignOptions
from higs_cli.synthesis.result import Delivered, DesignResult, SweepOutcome, controller_yaml

__all__ = ["design_controller", "DesignOptions", "DesignResult", "Delivered", "SweepOutcome", "LmiResult",
           "solve_gains", "controller_yaml"]
