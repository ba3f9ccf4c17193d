"""Benchmark of `higs certify` (a script, not a test): median wall time after imports.

Targets (issue 2): MEMS plant < 1 s; a 40-state 4x4 modal plant < 3 s.
Run: python3 benchmarks/bench_certify.py [--repeat N]
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    warnings.filterwarnings("ignore")
    import cvxpy  # noqa: F401  (imports are not part of the measured time)

    from higs_cli.io.files import load_plant
    from higs_cli.lti.models import random_collocated_modal
    from higs_cli.ni import certify
    from higs_cli.plant import Plant

    mems = load_plant("mems_2dof")
    wide = Plant(name="modal_40x4", ss=random_collocated_modal(np.random.default_rng(7), 20, 4,
                                                              omega_range=(10.0, 1e4), zeta_range=(1e-3, 0.1)))
    certify(mems)  # warm-up (first cvxpy problem compiles lazily)
    for plant, target in ((mems, 1.0), (wide, 3.0)):
        times, verdict = [], None
        for _ in range(args.repeat):
            t = time.perf_counter()
            r = certify(plant)
            times.append(time.perf_counter() - t)
            verdict = r.verdict
        med = statistics.median(times)
        print(f"{plant.name:12s} {plant.ss.n_states:3d} states  median {med:.3f} s  min {min(times):.3f} s  "
              f"(target < {target:g} s: {'ok' if med < target else 'MISSED'})  verdict {verdict}  "
              f"parts {', '.join(f'{k} {v:.3f}' for k, v in r.timings_s.items())}")


if __name__ == "__main__":
    main()
