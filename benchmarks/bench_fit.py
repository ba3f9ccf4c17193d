"""Benchmark of `higs fit` (a script, not a test): median wall time after imports.

Target (issue 12): a 2x2, 600-point FRD with 3 modes (1 % noise) fitted in < 2 s, certify included.
Also timed: the same data with the order rule (modes=None) and the kyp method.
Run: python3 benchmarks/bench_fit.py [--repeat N] [--threads auto|1]

``fit_frd`` itself limits BLAS to one thread (threadpoolctl) while it runs: on a shared, loaded
2-core host OpenBLAS's threads slowed its many small QR factorizations down by up to 10x.
``--threads 1`` (the default) also sets OPENBLAS_NUM_THREADS=1 before numpy loads; ``auto``
leaves the environment as it is.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
import warnings


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--threads", default="1", choices=("1", "auto"))
    args = ap.parse_args()
    if args.threads == "1":
        if "numpy" in sys.modules:
            raise SystemExit("--threads 1 must be set before numpy is imported")
        os.environ["OPENBLAS_NUM_THREADS"] = "1"
    warnings.filterwarnings("ignore")
    import cvxpy  # noqa: F401  (imports are not part of the measured time)
    import numpy as np

    from higs_cli.fit import fit_frd
    from higs_cli.io.files import load_plant
    from higs_cli.lti import freqresp
    from higs_cli.plant import FrequencyData

    ss = load_plant("chain3_mimo_2x2").ss  # 2x2, 3 modes (20, 49, 64 rad/s)
    w = np.geomspace(4.0, 320.0, 600)
    G = freqresp(ss, w)
    rng = np.random.default_rng(12)
    G = G * (1 + 0.01 * (rng.normal(size=G.shape) + 1j * rng.normal(size=G.shape)) / np.sqrt(2))
    frd = FrequencyData(w, G, "chain3_mimo_2x2, 600 points, 1 % noise")
    fit_frd(frd, modes=3)  # warm-up (cvxpy compiles its first problem lazily)
    for label, kw, target in (("modes=3", {"modes": 3}, 2.0), ("order rule", {}, None),
                              ("kyp, modes=3", {"modes": 3, "method": "kyp"}, None)):
        times, res = [], None
        for _ in range(args.repeat):
            t = time.perf_counter()
            res = fit_frd(frd, **kw)
            times.append(time.perf_counter() - t)
        med = statistics.median(times)
        verdict = f"(target < {target:g} s: {'ok' if med < target else 'MISSED'})" if target else ""
        print(f"2x2 600 pts {label:13s} median {med:.3f} s  min {min(times):.3f} s {verdict}  "
              f"certify {res.certify.verdict}, median misfit {res.misfit['median_rel']:.4f}, "
              f"parts {', '.join(f'{k} {v:.3f}' for k, v in res.timings_s.items())}")
    print(f"BLAS threads: {os.environ.get('OPENBLAS_NUM_THREADS', 'auto')}, cpu count {os.cpu_count()}")


if __name__ == "__main__":
    main()
