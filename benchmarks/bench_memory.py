"""Peak memory of long runs at the limits the tool accepts (issue 10: budgets).

Each run is a fresh ``higs`` process; its resident peak is ``ru_maxrss`` of that child
(:func:`resource.getrusage`). For every limit the benchmark first asks for far too much, takes
the largest accepted value from the one-line refusal (so it measures exactly what the tool
accepts, not a projection of it), runs there, and checks that 2 % past it is refused with one
line and exit 2:

1. ``higs simulate`` (discrete engine): the measured memory budget (``--duration``), also with
   ``--out DIR`` (CSV, plot, report) unless ``--no-out``;
2. ``higs simulate --engine continuous``: the cap of ``MAX_CONTINUOUS_SAMPLES`` output samples;
3. ``higs design``: the sweep-work limit (default grid, ``-q``) and the measured memory limit
   (a 2-point grid, no refinement, fixed gains, with ``--report`` and its comparison).

Every figure is printed with the CPU and the load average; the bound is ``--bound-gb`` (2 GB).

    python benchmarks/bench_memory.py [--no-out]
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from higs_cli.data import configs_dir, plants_dir

PLANT = plants_dir() / "mems_2dof.yaml"
CTRL = configs_dir() / "mems_2dof_paper.yaml"


def cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def child_peak(args: list[str], cwd: str | None = None) -> tuple[int, float, float, str]:
    """(exit code, peak RSS in MB, seconds, last stderr line) of ``higs ARGS`` in a fresh process."""
    code = ("import resource, subprocess, sys; r = subprocess.run(sys.argv[1:], capture_output=True, text=True); "
            "print(r.returncode, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, "
            "(r.stderr.strip().splitlines() or [''])[-1][:600], sep='\\t')")
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code, sys.executable, "-m", "higs_cli", *args],
                         capture_output=True, text=True, cwd=cwd).stdout.strip().split("\t")
    return int(out[0]), int(out[1]) / 1024, time.perf_counter() - t0, out[2] if len(out) > 2 else ""


def largest_accepted(args: list[str], cwd: str) -> tuple[float, str]:
    """The largest accepted ``--duration`` a refusal of ``higs ARGS`` states, and its line."""
    code, _mb, _s, line = child_peak(args, cwd)
    m = re.search(r"largest accepted value is ([0-9.e+-]+) s", line)
    if code != 2 or not m:
        raise SystemExit(f"expected a refusal naming the largest accepted value, got exit {code}: {line}")
    return float(m.group(1)), line


def load() -> str:
    return "/".join(f"{v:.1f}" for v in os.getloadavg())


def limit_case(label: str, base: list[str], too_much: str, bound: float, extra: list[str] = ()) -> bool:
    """Refusal far past the limit -> the largest accepted value; a run there; 2 % past it refused."""
    with tempfile.TemporaryDirectory() as tmp:
        most, line = largest_accepted(base + ["--duration", too_much], tmp)
        l0 = load()
        code, mb, s, last = child_peak(base + ["--duration", f"{most:g}", *extra], tmp)
        print(f"| {label} at its limit, --duration {most:g} | exit {code} | {mb:.0f} MB | {s:.0f} s | {l0} |")
        if code not in (0, 1):
            print(f"|   unexpected: {last} | | | | |")
    with tempfile.TemporaryDirectory() as tmp:
        past = f"{most * 1.02:.4g}"
        code2, mb2, s2, line2 = child_peak(base + ["--duration", past, *extra], tmp)
        left = os.listdir(tmp)
        print(f"| {label}, --duration {past} (2 % past) | exit {code2}{', wrote ' + str(left) if left else ''} "
              f"| {mb2:.0f} MB | {s2:.0f} s | {load()} |")
        print(f"|   refusal: {line2} | | | | |")
    return code in (0, 1) and mb < bound and code2 == 2 and not left


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-out", action="store_true", help="skip simulate --out at the limit (about 5 min)")
    ap.add_argument("--bound-gb", type=float, default=2.0)
    a = ap.parse_args()
    bound = a.bound_gb * 1000
    print(f"CPU: {cpu()} ({os.cpu_count()} logical); Python {platform.python_version()}; bound {a.bound_gb:g} GB "
          f"resident; load average at start {load()}")
    print("| run | exit | peak resident | wall | load (1/5/15 min) |")
    print("|---|---|---|---|---|")
    sim = ["simulate", str(PLANT), "--controller", str(CTRL)]
    ok = limit_case("simulate (discrete)", sim, "100", bound)
    if not a.no_out:
        ok &= limit_case("simulate (discrete) --out DIR", sim, "100", bound, ["--out", "out"])
    ok &= limit_case("simulate --engine continuous", sim + ["--engine", "continuous"], "10", bound)
    ok &= limit_case("design (default grid, -q)", ["design", str(PLANT), "-q"], "100", bound)
    ok &= limit_case("design --grid-points 2 --refine 0 --gain-fraction 1 --report DIR",
                     ["design", str(PLANT), "--grid-points", "2", "--refine", "0", "--gain-fraction", "1", "-q"],
                     "200", bound, ["--report", "rep"])  # 200 s: past the memory limit, within the work one
    print(f"load average at the end {load()}")
    print("within the bound" if ok else "OVER THE BOUND or unexpected exit")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
