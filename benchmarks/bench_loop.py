"""Benchmark of the loop certificate (a script, not a test): median wall time after imports.

Target (issue 11): the MEMS loop certificate with the paper's controller < 2 s after imports, for
each engine, the certified gain range included.
Run: python3 benchmarks/bench_loop.py [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    import clarabel  # noqa: F401  (imports are not part of the measured time)
    import scipy.linalg  # noqa: F401

    from higs_cli.io.files import load_controller, load_plant
    from higs_cli.loop import certify_loop

    plant, ctrl = load_plant("mems_2dof"), load_controller("mems_2dof_paper")
    certify_loop(plant, ctrl, engine="continuous", gain_range=False)  # warm-up (lazy imports inside)
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), cpu)
    except OSError:
        pass
    print(f"CPU: {cpu}, {os.cpu_count()} logical cores, load average {os.getloadavg()[0]:.2f}")
    for engine in ("continuous", "discrete"):
        for gain_range in (False, True):
            times, verdict = [], None
            for _ in range(args.repeat):
                t = time.perf_counter()
                r = certify_loop(plant, ctrl, engine=engine, gain_range=gain_range)
                times.append(time.perf_counter() - t)
                verdict = r.verdict
            med = statistics.median(times)
            what = "with gain range" if gain_range else "verdict only   "
            print(f"MEMS loop certificate, {engine:10s} {what}: median {med:.3f} s (min {min(times):.3f}) "
                  f"over {args.repeat}, verdict {verdict}; target < 2 s: {'ok' if med < 2 else 'MISSED'}")


if __name__ == "__main__":
    main()
