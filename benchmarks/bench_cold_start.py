"""Cold start, as a markdown table: fresh caches against warm ones, in fresh processes.

python benchmarks/bench_cold_start.py [--warm N] [--fresh-venv] [--skip-batch] [out.md]

Rows (wall seconds of whole `higs` processes, imports included):

- main job, ``higs design mems_2dof --report DIR``: cold = empty numba cache (``NUMBA_CACHE_DIR``) and
  empty cache of generated kernels (``HIGS_KERNEL_CACHE``), the state right after install (the
  generic kernels compile on their first import); warm = the same caches, median of N later runs.
  Targets: cold <= 12 s, warm <= 3 s on 2 cores.
- first simulate of a plant shape never run before, ``higs simulate chain3_mimo_2x2 --controller
  CTRL``, with the caches the main job left (the generic kernels compiled, this shape never seen),
  against the warm median of the same command. Target: first / warm <= 1.5.
- batch of the bundled library, ``higs batch PLANTS --steps certify,design,simulate``, cold (fresh
  caches) and warm. Target: under 60 s.

``--fresh-venv`` first builds a new virtual environment with this checkout installed (``pip install
-c constraints/ci.txt .``) and runs every row in it, as a first install does; otherwise the
current interpreter runs them with empty cache folders (the packages' own import caches are then
warm, so the cold rows are a lower bound). Also writes the `python -X importtime` top imports of
the warm main job's modules. Measure at low load; quote the table with the machine and load.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CHAIN3_CTRL = HERE / "configs" / "chain3_mimo_2x2_multi.yaml"


def _timed(python: str, args: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    p = subprocess.run([python, "-m", "higs_cli", *args], env=env, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if p.returncode not in (0, 1):   # 1: a negative verdict somewhere in the batch is still a run
        raise RuntimeError(f"higs {' '.join(args)} failed ({p.returncode}): {p.stderr.strip()[-400:]}")
    return dt


def _median(xs: list[float]) -> float:
    xs = sorted(xs)
    return xs[len(xs) // 2]


def _fresh_venv(folder: Path) -> str:
    """A new venv with this checkout installed; returns its python."""
    subprocess.run([sys.executable, "-m", "venv", str(folder)], check=True)
    py = str(folder / "bin" / "python")
    subprocess.run([py, "-m", "pip", "install", "-q", "-c", str(ROOT / "constraints" / "ci.txt"), str(ROOT)],
                   check=True)
    return py


def _imports(python: str, env: dict) -> list[tuple[float, str]]:
    p = subprocess.run([python, "-X", "importtime", "-c", "import higs_cli.cli.app, higs_cli.synthesis.core"],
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
    fresh, skip_batch = "--fresh-venv" in argv, "--skip-batch" in argv
    argv = [a for a in argv if a not in ("--fresh-venv", "--skip-batch")]
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        python = _fresh_venv(tmp / "venv") if fresh else sys.executable

        def caches(tag: str) -> dict:
            return dict(os.environ, NUMBA_CACHE_DIR=str(tmp / f"numba_{tag}"), HIGS_KERNEL_CACHE=str(tmp / f"kern_{tag}"))

        env = caches("main")
        design = ["design", "mems_2dof", "--report"]
        cold = _timed(python, design + [str(tmp / "r0")], env)
        warms = [_timed(python, design + [str(tmp / f"r{i + 1}")], env) for i in range(warm)]
        simulate = ["simulate", "chain3_mimo_2x2", "--controller", str(CHAIN3_CTRL), "--report"]
        first = _timed(python, simulate + [str(tmp / "s0")], env)
        again = [_timed(python, simulate + [str(tmp / f"s{i + 1}")], env) for i in range(warm)]
        rows = ["| run | wall s | target |", "|---|---|---|",
                f"| main job `higs design mems_2dof --report`, cold (empty caches) | {cold:.2f} | <= 12 |",
                f"| main job, warm (median of {warm}) | {_median(warms):.2f} | <= 3 |",
                f"| first `higs simulate` of a new shape (chain3_mimo_2x2), generic kernels cached | {first:.2f} | |",
                f"| the same simulate, warm (median of {warm}) | {_median(again):.2f} | |",
                f"| first / warm, new shape | {first / _median(again):.2f} | <= 1.5 |"]
        if not skip_batch:
            from higs_cli.data import plants_dir

            batch = ["batch", str(plants_dir()), "--steps", "certify,design,simulate", "--results"]
            envb = caches("batch")
            b_cold = _timed(python, batch + [str(tmp / "b0.jsonl")], envb)
            b_warm = _timed(python, batch + [str(tmp / "b1.jsonl")], envb)
            rows += [f"| batch of the library, certify + design + simulate, cold | {b_cold:.2f} | < 60 |",
                     f"| batch of the library, warm | {b_warm:.2f} | < 60 |"]
        imps = _imports(python, env)
    lines = rows + ["", f"{'Fresh venv' if fresh else 'This interpreter'}; NUMBA_CPU_NAME="
                    f"{os.environ.get('NUMBA_CPU_NAME', 'host')}; load average {os.getloadavg()[0]:.2f}, "
                    f"{os.cpu_count()} CPU(s).", "",
                    "Largest cumulative imports of `import higs_cli.cli.app, higs_cli.synthesis.core` (s):", ""]
    lines += [f"- {t:.3f} {name.strip()}" for t, name in imps]
    text = "\n".join(lines) + "\n"
    if argv:
        from higs_cli.io.atomic import write_text

        write_text(argv[0], text)
    return text


if __name__ == "__main__":
    print(main(sys.argv[1:]))
