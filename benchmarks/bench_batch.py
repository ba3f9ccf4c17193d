"""Batch certification throughput on the plant library: plants per second with 1 and 2 jobs.

Usage: ``python benchmarks/bench_batch.py [--steps certify] [--repeats 5] [--jobs 1,2] [--json out.json]``

Each configuration is run once to warm up (forkserver start, imports, numba/cvxpy caches), then
``--repeats`` times; the median wall time over the whole library is reported, with min and max.
Wall time includes process hand-off and the JSON-lines writes (fsync per plant), i.e. what
`higs batch plants/` costs. Timings depend on machine load; run on an idle machine.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from higs_cli.batch.core import BatchOptions, discover, run_batch  # noqa: E402
from higs_cli.batch.steps import parse_steps  # noqa: E402
from higs_cli.data import plants_dir  # noqa: E402


def measure(files: list[str], steps: tuple[str, ...], jobs: int, repeats: int, tmp: Path) -> dict:
    opts = BatchOptions(steps=steps, jobs=jobs, results_path=str(tmp / f"bench-{jobs}.jsonl"))
    warm = run_batch(files, opts)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = run_batch(files, opts)
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    per_plant = {Path(r["plant_file"]).stem: r["seconds"] for r in res.records}
    work = sum(per_plant.values())
    return {"jobs": jobs, "plants": len(files), "median_s": med, "min_s": min(times), "max_s": max(times),
            "plants_per_s": len(files) / med, "counts": res.counts, "warmup_s": warm.seconds,
            "work_s": work, "bound_s": max(max(per_plant.values()), work / jobs),
            "slowest_plants": sorted(per_plant.items(), key=lambda kv: -kv[1])[:3]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", default="certify")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--jobs", default="1,2")
    ap.add_argument("--plants", default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    steps = parse_steps(args.steps)
    files = discover([args.plants or str(plants_dir())])
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for jobs in (int(j) for j in args.jobs.split(",")):
            rows.append(measure(files, steps, jobs, args.repeats, Path(tmp)))
    print(f"higs batch throughput, steps={','.join(steps)}, {len(files)} plants, "
          f"median of {args.repeats} runs")
    print("(bound s = max(longest plant, sum of per-plant times / jobs) in the last run: no schedule beats it)")
    print(f"{'jobs':>4} {'median s':>9} {'min s':>7} {'max s':>7} {'plants/s':>9} {'bound s':>8}  counts")
    for r in rows:
        print(f"{r['jobs']:>4} {r['median_s']:9.3f} {r['min_s']:7.3f} {r['max_s']:7.3f} "
              f"{r['plants_per_s']:9.2f} {r['bound_s']:8.3f}  {r['counts']}")
    for r in rows:
        print(f"jobs={r['jobs']}: slowest plants (s): " +
              ", ".join(f"{k} {v:.3f}" for k, v in r["slowest_plants"]))
    if args.json:
        from higs_cli.io.atomic import write_json

        write_json(args.json, {"steps": list(steps), "repeats": args.repeats, "results": rows})


if __name__ == "__main__":
    main()
