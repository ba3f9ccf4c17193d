"""Scaling of `higs certify` on collocated modal plants (a script, not a test).

For n = 20, 50, 100, 200, 400 states (m = 4..8 ports) each size runs in its own process (so the
peak RSS is that size's): write the plant as YAML, load it, certify it, and print one row with the
total time, the time per stage (YAML load, structural checks, frequency test, LMI/certificate),
the CPU time of certify (less sensitive to other jobs on a shared host than the wall times), peak RSS,
the verdict and the evidence the verdict rests on (SDP, explicit certificate, or skipped).
Target (issue 15 item 5): growth no faster than n^3, 200 states under 10 s.
Run: python benchmarks/bench_certify_scaling.py [--sizes 20 50 100 200 400]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

PORTS = {20: 4, 50: 4, 100: 6, 200: 8, 400: 8}


def _yaml_text(name: str, ss) -> str:
    def mat(M):
        return "\n".join("    - [" + ", ".join(repr(float(v)) for v in row) + "]" for row in np.atleast_2d(M))

    return (f"name: {name}\nstate_space:\n  A:\n{mat(ss.A)}\n  B:\n{mat(ss.B)}\n  C:\n{mat(ss.C)}\n"
            f"  D:\n{mat(ss.D)}\n")


def _evidence(r) -> str:
    cert = r.certificate
    if cert is not None and cert.verified:
        return "explicit certificate (no SDP)" if "no SDP" in cert.solver_status else "SDP certificate"
    if any(n.startswith("lmi: skipped") for n in r.notes):
        return "skipped: frequency test + residue checks"
    return "no certificate"


def child(n: int, seed: int) -> dict:
    warnings.filterwarnings("ignore")
    from higs_cli.io.files import load_plant
    from higs_cli.lti.models import random_collocated_modal
    from higs_cli.ni import certify

    m = PORTS.get(n, 4)
    ss = random_collocated_modal(np.random.default_rng(seed), n // 2, m, omega_range=(10.0, 1e4),
                                 zeta_range=(1e-3, 0.05))
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"modal_{n}.yaml"
        path.write_text(_yaml_text(f"modal_{n}", ss))
        size_kb = path.stat().st_size / 1024
        t = time.perf_counter()
        plant = load_plant(path)
        t_load = time.perf_counter() - t
    t, c = time.perf_counter(), time.process_time()
    r = certify(plant)
    t_cert, c_cert = time.perf_counter() - t, time.process_time() - c
    tm = r.timings_s
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: kB
    return {"n": n, "m": m, "yaml_kb": round(size_kb, 1), "load_s": t_load, "structural_s": tm.get("structural", 0.0),
            "frequency_s": tm.get("frequency", 0.0), "lmi_s": tm.get("lmi", 0.0), "certify_s": t_cert,
            "total_s": t_load + t_cert, "certify_cpu_s": c_cert, "peak_rss_mb": rss, "verdict": r.verdict, "evidence": _evidence(r)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="*", default=[20, 50, 100, 200, 400])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        print(json.dumps(child(args.child, args.seed)))
        return
    cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                if ln.startswith("model name")), "?") if Path("/proc/cpuinfo").exists() else "?"
    print(f"# CPU: {cpu}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start")
    cols = ["n", "m", "yaml_kb", "load_s", "structural_s", "frequency_s", "lmi_s", "total_s", "certify_cpu_s",
            "peak_rss_mb", "verdict", "evidence"]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    rows = []
    for n in args.sizes:
        out = subprocess.run([sys.executable, __file__, "--child", str(n), "--seed", str(args.seed)],
                             capture_output=True, text=True, check=True)
        row = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(row)
        print("| " + " | ".join(f"{row[c]:.3g}" if isinstance(row[c], float) else str(row[c]) for c in cols) + " |",
              flush=True)
    if len(rows) >= 2:
        a, b = rows[-2], rows[-1]
        k = np.log(b["total_s"] / a["total_s"]) / np.log(b["n"] / a["n"])
        print(f"# growth exponent of total time between n = {a['n']} and {b['n']}: {k:.2f}")
    print(f"# load average {os.getloadavg()[0]:.1f} at end")


if __name__ == "__main__":
    main()
