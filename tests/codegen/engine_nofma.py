"""Run the discrete engine with numba told to target a CPU without FMA; save y and u (npz).

Usage: python engine_nofma.py OUT.npz CASCADE_YAML. Run in a subprocess with NUMBA_CPU_NAME=generic
(and a private NUMBA_CACHE_DIR): then the engine's plant update cannot be contracted either.
"""

import sys

import numpy as np

from higs_cli.io.files import load_controller, load_plant
from higs_cli.plant import Implementation
from higs_cli.sim.engine import simulate
from higs_cli.sim.scenarios import Scenario

CASES = {"mems_d0": ("mems_2dof", None, Implementation(delay_samples=0)),
         "mems_d1": ("mems_2dof", None, Implementation(delay_samples=1, output_limit=(0.05,))),
         "cascade": ("chain2_collocated", "CASCADE", None)}


def run(name, cascade_yaml):
    plant_name, ctrl_name, override = CASES[name]
    plant = load_plant(plant_name)
    ctrl = load_controller(cascade_yaml if ctrl_name == "CASCADE" else "mems_2dof_paper")
    cl = simulate(plant, ctrl, Scenario(), implementation=override).closed_loop
    return cl.y, cl.u


if __name__ == "__main__":
    out = {}
    for case in CASES:
        out[f"{case}_y"], out[f"{case}_u"] = run(case, sys.argv[2])
    np.savez(sys.argv[1], **out)
