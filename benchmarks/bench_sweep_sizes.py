"""Sweep and single-run speed for three plant sizes, as a markdown table (figures of `higs bench`).

python benchmarks/bench_sweep_sizes.py [--repeats N] [out.md]

Rows: MEMS (4 states, 2x2, paper controller), chain3_mimo_2x2 (6 states) and large_modal_4x4
(44 states) with the controllers in benchmarks/configs/. Every row carries the plain generic numba
loop timed in the same run (the yardstick that cancels machine drift), the fraction of the
measured FMA throughput, the sweep's flop rate relative to the MEMS row's, and the time to
generate and compile the sweep kernel in a fresh process with empty caches (a 0.002 s sweep of
128 runs; imports not counted). Timings depend on the machine and its load: quote them with the
machine.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

from higs_cli.data import bundled
from higs_cli.sim.benchmark import run_benchmark

HERE = Path(__file__).resolve().parent
LOOPS = [(None, None),
         (bundled("chain3_mimo_2x2"), HERE / "configs" / "chain3_mimo_2x2_multi.yaml"),
         (bundled("large_modal_4x4"), HERE / "configs" / "large_modal_4x4_multi.yaml")]


def _cpu() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def _compile_s(plant, ctrl) -> float | None:
    """Seconds for the first sweep call in a fresh process with empty numba and kernel caches."""
    code = ("import sys, time; from higs_cli.sim.benchmark import sweep_args; from higs_cli.sim import sweep; "
            "a = sweep_args(128, 0.002, sys.argv[1] or None, sys.argv[2] or None); t = time.perf_counter(); "
            "sweep(*a, threads=1); print(time.perf_counter() - t)")
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(tmp, "numba"), HIGS_KERNEL_CACHE=os.path.join(tmp, "k"))
        try:
            out = subprocess.run([sys.executable, "-c", code, str(plant or ""), str(ctrl or "")], env=env,
                                 capture_output=True, text=True, timeout=900, check=True).stdout
            return float(out.strip().splitlines()[-1])
        except (subprocess.SubprocessError, ValueError, IndexError):
            return None


def main(argv: list[str]) -> str:
    repeats = 5
    if "--repeats" in argv:
        i = argv.index("--repeats")
        repeats = int(argv[i + 1])
        argv = argv[:i] + argv[i + 2:]
    rows = ["| plant | states | sweep kernel | single steps/s | sweep sim-steps/s | generic loop steps/s "
            "| single / generic | sweep / generic | flops/step | sweep flop/s per thread | per flop vs MEMS "
            "| sweep % of FMA peak | sweep peak MB | sweep kernel compile s |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    mems_rate = None
    load0 = os.getloadavg()[0]
    for plant, ctrl in LOOPS:
        r = run_benchmark(repeats=repeats, plant_path=plant and str(plant), controller_path=ctrl and str(ctrl),
                          progress=lambda m: print(f"... {m}", file=sys.stderr))
        rss = "n/a" if r.batch_peak_rss_mb is None else f"{r.batch_peak_rss_mb:.0f}"
        rate = r.batch_sim_steps_per_s * r.flops_per_step / r.batch_threads
        mems_rate = mems_rate or rate
        print("... compile time (fresh process, empty caches)", file=sys.stderr)
        comp = _compile_s(plant, ctrl)
        rows.append(f"| {r.plant} | {r.states} | {r.sweep_kernel} | {r.single_steps_per_s:.3g} | "
                    f"{r.batch_sim_steps_per_s:.3g} | {r.reference_generic_steps_per_s:.3g} | "
                    f"{r.single_vs_reference:.1f}x | {r.batch_vs_reference:.1f}x | {r.flops_per_step} | "
                    f"{rate:.3g} | {rate / mems_rate:.2f}x | {100 * r.batch_fraction_of_fma_peak:.1f} % | {rss} | "
                    f"{'n/a' if comp is None else f'{comp:.1f}'} |")
    text = "\n".join(rows) + f"\n\nMachine: {_cpu()}, {r.cpu_count} CPU(s), load average {load0:.1f} at the start, " \
                             f"{os.getloadavg()[0]:.1f} at the end; medians of {repeats}, {r.batch_threads} sweep thread(s).\n"
    if argv:
        from higs_cli.io.atomic import write_text

        write_text(argv[0], text)
    return text


if __name__ == "__main__":
    print(main(sys.argv[1:]))
