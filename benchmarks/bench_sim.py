"""Simulation engine benchmark (same figures as `higs bench`): python benchmarks/bench_sim.py [out.json]."""

from __future__ import annotations

import json
import sys

from higs_cli.io.serialize import to_jsonable
from higs_cli.sim.benchmark import run_benchmark

if __name__ == "__main__":
    res = run_benchmark(progress=lambda m: print(f"... {m}", file=sys.stderr))
    text = json.dumps(to_jsonable(res.to_dict()), indent=2)
    print(text)
    if len(sys.argv) > 1:
        from higs_cli.io.atomic import write_text

        write_text(sys.argv[1], text + "\n")
