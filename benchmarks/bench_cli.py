"""Benchmark of the CLI start-up (a script, not a test): `higs --help` wall time.

Target (issue 2): under 0.3 s. Each run is a fresh interpreter, as a user's shell starts it.
Run: python3 benchmarks/bench_cli.py [--repeat N]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=11)
    args = ap.parse_args()
    exe = shutil.which("higs")
    cmd = [exe, "--help"] if exe else [sys.executable, "-m", "higs_cli", "--help"]
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - t0)
    # The yardstick (issue 14): `higs --help` within 3x a bare `import rich, typer` on the same host,
    # so the ratio, not the absolute time, is what a busy machine cannot spoil.
    bare = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import rich, typer"], check=True)
        bare.append(time.perf_counter() - t0)
    ratio = statistics.median(times) / statistics.median(bare)
    print(json.dumps({"help_median_s": statistics.median(times), "help_min_s": min(times),
                      "bare_import_rich_typer_median_s": statistics.median(bare),
                      "ratio_to_bare_import": round(ratio, 2), "ratio_target": 3.0,
                      "repeats": args.repeat, "cpu_count": os.cpu_count(),
                      "load_average_1min": round(os.getloadavg()[0], 2), "target_s": 0.3}, indent=2))


if __name__ == "__main__":
    main()
