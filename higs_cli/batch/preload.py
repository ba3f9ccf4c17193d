"""Imported once by the batch forkserver so every worker starts with the heavy modules loaded.

Each import is guarded: a module that fails to import here fails later, in the worker, as an
error row for the plants that need it, instead of taking the forkserver (and every plant) down.
"""

import importlib

for _name in ("numpy", "scipy.linalg", "scipy.optimize", "yaml", "cvxpy", "clarabel", "higs_cli.io.files", "higs_cli.batch.worker", "higs_cli.batch.steps",
              "higs_cli.ni", "higs_cli.synthesis", "higs_cli.synthesis.core", "higs_cli.sim.engine"):
    try:
        importlib.import_module(_name)
    except Exception:  # noqa: BLE001 - see the module docstring
        pass
