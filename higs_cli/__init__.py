"""higs: design and verify HIGS controllers for negative-imaginary plants.

>>> import higs_cli
>>> plant = higs_cli.load_plant("mems_2dof")          # the bundled MEMS device, or any plant file
>>> print(higs_cli.certify(plant).verdict)
ni_within_precision
>>> p = higs_cli.Plant.from_matrices([[0, 1], [-4, -0.4]], [[0], [1]], [[1, 0]])
>>> print(higs_cli.certify(p).verdict)
strictly_ni
>>> ctrl = higs_cli.load_controller("mems_2dof_paper")
>>> print(higs_cli.certify_loop(plant, ctrl).verdict)   # the loop certificate, every omega_h
certified

Every name is imported on first use (PEP 562), so ``import higs_cli`` and ``higs --help`` load no
numerical library.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import Any

__version__ = "0.1.0"

# public name -> (module, attribute); modules are imported on first access
_LAZY: dict[str, tuple[str, str]] = {
    "load_plant": ("higs_cli.io.files", "load_plant"),
    "load_controller": ("higs_cli.io.files", "load_controller"),
    "Plant": ("higs_cli.plant", "Plant"),
    "StateSpace": ("higs_cli.plant", "StateSpace"),
    "FrequencyData": ("higs_cli.plant", "FrequencyData"),
    "Implementation": ("higs_cli.plant", "Implementation"),
    "Controller": ("higs_cli.controller", "Controller"),
    "certify": ("higs_cli.api", "certify"),
    "certify_family": ("higs_cli.api", "certify_family"),
    "design": ("higs_cli.api", "design"),
    "simulate": ("higs_cli.api", "simulate"),
    "describing_function": ("higs_cli.api", "describing_function"),
    "frequency_response": ("higs_cli.api", "frequency_response"),
    "DesignOptions": ("higs_cli.synthesis.options", "DesignOptions"),
    "Scenario": ("higs_cli.sim.scenarios", "Scenario"),
    "CertifyResult": ("higs_cli.ni.result", "CertifyResult"),
    "DesignResult": ("higs_cli.synthesis.result", "DesignResult"),
    "SimResult": ("higs_cli.sim.engine", "SimResult"),
    "FreqResult": ("higs_cli.freq.loop", "FreqResult"),
    "HigsError": ("higs_cli.errors", "HigsError"),
    "InputError": ("higs_cli.errors", "InputError"),
    "ArgumentError": ("higs_cli.errors", "ArgumentError"),
    "NegativeResult": ("higs_cli.errors", "NegativeResult"),
    # added by other parts of the project; public only where their module exists
    "fit_frd": ("higs_cli.fit", "fit_frd"),
    "certify_loop": ("higs_cli.loop", "certify_loop"),
}


def _exists(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ImportError:  # a parent package is missing
        return False


_OPTIONAL = ("fit_frd", "certify_loop")
__all__ = [n for n in _LAZY if n not in _OPTIONAL or _exists(_LAZY[n][0])]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module, attr = _LAZY[name]
        if not _exists(module):
            raise AttributeError(f"module {__name__!r} has no attribute {name!r} ({module} is not installed)")
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value  # later look-ups skip __getattr__
        return value
    if not name.startswith("_") and _exists(f"{__name__}.{name}"):  # subpackages: higs_cli.ni, higs_cli.codegen, ...
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*__all__, "__version__"])

