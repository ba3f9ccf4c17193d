"""``higs design``: K_h from the stability LMI, omega_h from a simulated sweep (docs/theory.md §4 and §8).

Public API: :func:`design`, :class:`DesignOptions`, :class:`DesignResult`, :func:`solve_gains`,
:class:`LmiResult`, :func:`controller_yaml`.

``higs_cli.design`` is both this package and the API function :func:`higs_cli.api.design`: importing the
package makes Python bind ``higs_cli.design`` to it, so the package is callable and calling it is that
function (``higs_cli.design(plant, margin=0.1)``), whichever was touched first.
"""

import inspect as _inspect
import sys as _sys
import types as _types

from higs_cli.design.core import design
from higs_cli.design.lmi import LmiResult, solve_gains
from higs_cli.design.options import DesignOptions
from higs_cli.design.result import DesignResult, SweepOutcome, controller_yaml

__all__ = ["design", "DesignOptions", "DesignResult", "SweepOutcome", "LmiResult", "solve_gains",
           "controller_yaml"]


class _CallablePackage(_types.ModuleType):
    def __call__(self, *args, **kwargs):
        from higs_cli.api import design as api_design

        return api_design(*args, **kwargs)


def _install() -> None:
    from higs_cli import api

    module = _sys.modules[__name__]
    module.__class__ = _CallablePackage
    module.__signature__ = _inspect.signature(api.design)


_install()
