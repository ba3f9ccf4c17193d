"""Cold and warm `higs design mems_2dof --report DIR` end to end, in fresh processes.

python benchmarks/bench_cold_start.py [--warm N] [out.md]

Cold = the state right after install: empty numba cache (``NUMBA_CACHE_DIR``) and empty cache of
generated kernels (``HIGS_KERNEL_CACHE``), both pointed at a new temporary folder. Warm = the same
folders, second and later runs. The cold run forces the warm-up helper (``HIGS_WARMUP=1``: a
process compiling the sweep and comparison kernels while certify runs, which by default starts only
when a core is idle); a second cold run without it (``HIGS_WARMUP=0``) shows what it buys. Also
writes the `python -X importtime` top imports of a warm run and the core's stage times.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _run(env: dict, out: Path) -> float:
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "higs_cli", "design", "mems_2dof", "--report", str(out)],
                       env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"higs design failed ({p.returncode}): {p.stderr.strip()[-400:]}")
    return dt


def _imports(env: dict) -> list[tuple[float, str]]:
    p = subprocess.run([sys.executable, "-X", "importtime", "-c", "import higs_cli.cli.app, higs_cli.synthesis.core"],
                       env=env, capture_output=True, text=True)
    rows = []
    for line in p.stderr.splitlines():
        parts = line.split("|")
        if len(parts) == 3 and parts[1].strip().isdigit():
            rows.append((int(parts[1]) / 1e6, parts[2].rstrip()))
    return sorted(rows, reverse=True)[:12]


def main(argv: list[str]) -> str:
    warm = 3
    if "--warm" in argv:
        i = argv.index("--warm")
        warm = int(argv[i + 1])
        argv = argv[:i] + argv[i + 2:]
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba"), HIGS_KERNEL_CACHE=str(Path(tmp) / "kern"),
                   HIGS_WARMUP="1")
        env0 = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba0"), HIGS_KERNEL_CACHE=str(Path(tmp) / "kern0"),
                    HIGS_WARMUP="0")
        cold0 = _run(env0, Path(tmp) / "c0")
        cold = _run(env, Path(tmp) / "r0")
        warms = sorted(_run(env, Path(tmp) / f"r{i + 1}") for i in range(warm))
        imps = _imports(env)
        core = json.loads((Path(tmp) / f"r{warm}" / "design.json").read_text()).get("timings_s", {})
    med = warms[len(warms) // 2]
    lines = ["| run | wall s |", "|---|---|", f"| cold (empty caches), no warm-up helper | {cold0:.2f} |",
             f"| cold (empty caches), warm-up helper | {cold:.2f} |",
             f"| warm (median of {warm}) | {med:.2f} |",
             f"| cold / warm, no helper | {cold0 / med:.2f} |", f"| cold / warm, helper | {cold / med:.2f} |", "",
             "Core stages of the last warm run (s): " + ", ".join(f"{k} {v:.2f}" for k, v in core.items()), "",
             "Largest cumulative imports of `import higs_cli.cli.app, higs_cli.synthesis.core` (s):", ""]
    lines += [f"- {t:.3f} {name.strip()}" for t, name in imps]
    text = "\n".join(lines) + f"\n\nload average {os.getloadavg()[0]:.2f}, {os.cpu_count()} CPU(s)\n"
    if argv:
        from higs_cli.io.atomic import write_text

        write_text(argv[0], text)
    return text


if __name__ == "__main__":
    print(main(sys.argv[1:]))
