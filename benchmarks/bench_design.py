"""Wall time of the README's main-job command, cold and warm numba cache.

    python benchmarks/bench_design.py [--repeat 3] [--json out.json]

Runs ``higs design plants/mems_2dof.yaml --report DIR`` as a user would (a fresh process each
time, imports included). "cold" uses an empty NUMBA_CACHE_DIR, so the batch kernels compile;
"warm" reruns with the cache that the cold run filled. The target is < 10 s warm on the 2-core
development machine; the figures depend on machine load, so quote them with the load.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(cmd: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if proc.returncode != 0:
        sys.exit(f"command failed ({proc.returncode}): {' '.join(cmd)}\n{proc.stderr}")
    return dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="warm runs")
    ap.add_argument("--json", type=Path, default=None, help="write the figures as JSON")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba"))
        out = Path(tmp) / "design"
        cmd = [sys.executable, "-m", "higs_cli", "design", "mems_2dof", "--report", str(out),
               "--json", str(Path(tmp) / "design.json"), "-q"]
        cold = run(cmd, env)
        warm = [run(cmd, env) for _ in range(args.repeat)]
        timings = json.loads((Path(tmp) / "design.json").read_text()).get("timings_s", {})
        runs = json.loads((Path(tmp) / "design.json").read_text())["sweep"]["runs"]
        t_imp = run([sys.executable, "-c", "import higs_cli.cli.app"], env)
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    res = {"command": "higs design plants/mems_2dof.yaml --report DIR", "cold_s": cold,
           "warm_s": warm, "warm_median_s": statistics.median(warm), "sweep_runs": runs,
           "core_timings_s_last_warm": timings, "cli_import_s": t_imp, "load_avg_1min": load,
           "cpus": os.cpu_count()}
    print(f"higs design plants/mems_2dof.yaml --report DIR  ({runs} sweep runs, {os.cpu_count()} CPUs, load {load:.2f})")
    print(f"  cold numba cache: {cold:6.2f} s")
    print(f"  warm:             {statistics.median(warm):6.2f} s median of {len(warm)} ({', '.join(f'{w:.2f}' for w in warm)})")
    print("  core (last warm): " + ", ".join(f"{k} {v:.2f} s" for k, v in timings.items()))
    if args.json is not None:
        args.json.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
