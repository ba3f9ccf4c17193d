"""Sweep and single-run speed for four plant sizes, as a markdown table (figures of `higs bench`).

python benchmarks/bench_sweep_sizes.py [--repeats N] [out.md]

Rows: MEMS (4 states, 2x2, paper controller), chain3_mimo_2x2 (6 states), a 20-state 4x4 modal
plant (benchmarks/configs/modal20_4x4.yaml) and large_modal_4x4 (44 states), with the controllers
in benchmarks/configs/. Every row gives the ratios to the yardstick (the loop of
../shared/bench/refsim.py on the same plant and run, timed in the same process: machine speed
and load cancel) for the generic kernels (what runs by default) and the generated accelerators
(single runs, forced; up to 16 states), the fraction of the measured FMA throughput, the sweep's peak memory,
and the first sweep call in a fresh process with empty caches (a 0.002 s sweep of 128 runs,
imports not counted: the generic kernel loads from the numba cache of the install, so this is
the cost of a new plant shape). Quote the table with the machine, its CPU flags and load; run it
again with NUMBA_CPU_NAME=haswell and a fresh NUMBA_CACHE_DIR for an AVX2-only CPU.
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
         (HERE / "configs" / "modal20_4x4.yaml", HERE / "configs" / "modal20_4x4_multi.yaml"),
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
    """Seconds for the first sweep call of a plant shape in a fresh process (empty kernel cache,
    the install's numba cache for the generic kernels, imported before the clock starts)."""
    code = ("import sys, time; from higs_cli.sim.benchmark import sweep_args; from higs_cli.sim import sweep; "
            "import higs_cli.sim.kernels; "
            "a = sweep_args(128, 0.002, sys.argv[1] or None, sys.argv[2] or None); t = time.perf_counter(); "
            "sweep(*a, threads=1); print(time.perf_counter() - t)")
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, HIGS_KERNEL_CACHE=os.path.join(tmp, "k"))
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
    rows = ["| plant | states | yardstick steps/s | single / yardstick | single accelerated / yardstick "
            "| sweep / yardstick | flops/step | sweep flop/s per thread "
            "| sweep % of FMA peak | sweep peak MB | first sweep of the shape s |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    load0 = os.getloadavg()[0]
    for plant, ctrl in LOOPS:
        r = run_benchmark(repeats=repeats, plant_path=plant and str(plant), controller_path=ctrl and str(ctrl),
                          progress=lambda m: print(f"... {m}", file=sys.stderr))
        rss = "n/a" if r.batch_peak_rss_mb is None else f"{r.batch_peak_rss_mb:.0f}"
        rate = r.batch_sim_steps_per_s * r.flops_per_step / r.batch_threads
        print("... first sweep of the shape (fresh process)", file=sys.stderr)
        comp = _compile_s(plant, ctrl)

        def ratio(v):
            return "n/a" if v is None else f"{v:.1f}x"

        rows.append(f"| {r.plant} | {r.states} | {r.reference_generic_steps_per_s:.3g} | {ratio(r.single_vs_reference)} | "
                    f"{ratio(r.single_accelerated_vs_reference)} | {ratio(r.batch_vs_reference)} | "
                    f"{r.flops_per_step} | {rate:.3g} | "
                    f"{100 * r.batch_fraction_of_fma_peak:.1f} % | {rss} | {'n/a' if comp is None else f'{comp:.2f}'} |")
    text = "\n".join(rows) + f"\n\nMachine: {_cpu()} ({r.cpu_flags}; NUMBA_CPU_NAME=" \
                             f"{os.environ.get('NUMBA_CPU_NAME', 'host')}), {r.cpu_count} CPU(s), load average " \
                             f"{load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end; medians of {repeats}, " \
                             f"{r.batch_threads} sweep thread(s).\n"
    if argv:
        from higs_cli.io.atomic import write_text

        write_text(argv[0], text)
    return text


if __name__ == "__main__":
    print(main(sys.argv[1:]))
