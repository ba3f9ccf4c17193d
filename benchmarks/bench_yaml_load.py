"""Plant YAML loading time before and after the bulk row parser (a script, not a test).

Plants of about 60 KB, 250 KB and 1 MB: random collocated modal models
(``higs_cli.lti.models.random_collocated_modal``) written by the project's plant writer
(``higs_cli.io.model_file.fitted_plant_yaml``, full ``repr`` precision, flow rows wrapped at 120
columns), and the 1 MB one also in ``yaml.safe_dump``'s default block style (one number a line).
For each: the loader as it was (pure-Python SafeLoader, every number one by one), ``read_yaml``
now, the whole ``load_plant`` now, and plain ``yaml.CSafeLoader`` (libyaml, no printed precision)
as a reference. All columns are measured in the same run; the table prints the CPU and load.
Run: python benchmarks/bench_yaml_load.py [--repeat 5] [--old-repeat 1]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import yaml

CASES = ((60, "writer"), (250, "writer"), (1000, "writer"), (1000, "block"))


def _plant_text(n_states: int, ports: int) -> str:
    from higs_cli.io.model_file import fitted_plant_yaml
    from higs_cli.lti.models import random_collocated_modal

    ss = random_collocated_modal(np.random.default_rng(n_states), n_states // 2, ports)
    plant = SimpleNamespace(name=f"modal_{n_states}", ss=ss, frd=None)
    result = SimpleNamespace(plant=plant, poles=[], misfit={"median_rel": 0.0, "max_rel": 0.0},
                             method="random_collocated_modal", order=n_states)
    return fitted_plant_yaml(result, None)


def _sized(target_kb: int, ports: int = 8) -> tuple[int, str]:
    """A plant file of about target_kb: the size grows about as n**2; two scaling steps from n = 40."""
    n, text = 40, _plant_text(40, ports)
    for _ in range(2):
        n = max(2, int(round(n * (target_kb * 1024 / len(text)) ** 0.5 / 2)) * 2)
        text = _plant_text(n, ports)
    return n, text


def _median_time(fn, repeat: int) -> tuple[float, float]:
    """Median wall-clock and CPU (process) seconds: on a shared host the CPU time shows the work."""
    wall, cpu = [], []
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return statistics.median(wall), statistics.median(cpu)


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5, help="runs of the new loader (median)")
    ap.add_argument("--old-repeat", type=int, default=1, help="runs of the old loader (median)")
    args = ap.parse_args()
    from higs_cli.io.files import load_plant
    from higs_cli.io.yaml_fields import _Loader, read_yaml

    print(f"CPU: {_cpu()}, {os.cpu_count()} logical CPUs; load average at start: "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}; libyaml: {yaml.__with_libyaml__}")
    print("| file | states x ports | numbers | old loader: wall / CPU (s) | read_yaml now: wall / CPU (s) "
          "| load_plant now: wall / CPU (s) | speed-up (CPU) | load_plant CPU s per MB | CSafeLoader, no precision: wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as d:
        for kb, style in CASES:
            n, text = _sized(kb)
            if style == "block":  # the same plant as yaml.safe_dump writes it by default: one number per line
                text = yaml.dump(yaml.load(text, Loader=yaml.SafeLoader),
                                 Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper), sort_keys=False)
            path = Path(d) / f"modal_{n}.yaml"
            path.write_text(text)
            size_mb = len(text.encode()) / 2**20
            numbers = n * n + 2 * 8 * n + 64
            new = _median_time(lambda p=path: read_yaml(p), args.repeat)
            plant = _median_time(lambda p=path: load_plant(p), args.repeat)
            old = _median_time(lambda t=text: yaml.load(t, Loader=_Loader), args.old_repeat)  # noqa: S506
            c_wall = _median_time(lambda t=text: yaml.load(t, Loader=yaml.CSafeLoader), 1)[0] \
                if yaml.__with_libyaml__ else float("nan")
            print(f"| {len(text.encode()) / 1024:.0f} KB, {style} | {n} x 8 | {numbers} | {old[0]:.1f} / {old[1]:.1f} | "
                  f"{new[0]:.3f} / {new[1]:.3f} | {plant[0]:.3f} / {plant[1]:.3f} | {old[1] / new[1]:.0f}x | "
                  f"{plant[1] / size_mb:.2f} | {c_wall:.2f} |", flush=True)
    print(f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
