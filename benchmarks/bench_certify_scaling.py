"""Scaling of `higs certify`: modal and dense plants, and the real models (a script, not a test).

Each row runs in its own process (so the peak RSS is that row's): build the plant, certify an 80-state
plant once (imports and numba cache loads, not timed), certify the plant, and time numpy's
eigenvalues of one dense random matrix of the same size in the same process, before and after (the
yardstick, the smaller of the two: machine speed and load drifts cancel in the ratio), with one BLAS
thread as certify runs (``ratio``) and with numpy's default threads (``ratio_mt``). Plants:

- ``modal``: a random collocated modal plant (``random_collocated_modal``, modes 10 rad/s .. 10 krad/s,
  zeta 1e-3 .. 0.05), A block diagonal (one 2x2 block per mode): the structured frequency test uses
  the blocks of A directly;
- ``dense``: the same plant after a random orthogonal change of coordinates (A, B, C dense, the
  same G(s)): the modal basis of A is computed once and reused;
- the real models of ``../shared/real_models`` (read from there, never copied; ``--real`` names them,
  ``--real-dir`` says where they are).

Columns: the certify wall and CPU time, the yardstick, their ratio, peak RSS, the verdict, how the
frequency test found its candidates (``modal-covering`` or ``even-pencil``) and the evidence of the
verdict. Per kind the growth exponent of the certify time is fitted over the sizes (least squares in
log-log) and given between the last two sizes. Targets (issue 23 item 4): the 1,006-state FOM model
in at most 2x the yardstick and under 500 MB, a dense 800-state plant in at most 6x.

Run: python benchmarks/bench_certify_scaling.py [--sizes 100 200 400 800 1600] [--kinds modal dense]
     [--real fom beam iss ...] [--real-dir ../shared/real_models]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

PORTS = {20: 4, 50: 4, 100: 6, 200: 8}  # larger sizes: 8 ports
REAL_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "real_models"
REAL = ("fom", "beam", "iss", "iss_colloc", "heat_colloc", "random", "cdplayer", "building_pos")


def _evidence(r) -> str:
    cert = r.certificate
    if cert is not None and cert.verified:
        return "explicit certificate (no SDP)" if "no SDP" in cert.solver_status else "SDP certificate"
    if any(n.startswith("lmi: skipped") for n in r.notes):
        return "skipped: frequency test + residue checks"
    return "no certificate"


def _plant(kind: str, n: int, seed: int, real_dir: Path):
    from higs_cli.io.files import load_plant
    from higs_cli.lti.models import random_collocated_modal
    from higs_cli.plant import Plant, StateSpace

    if kind not in ("modal", "dense"):
        return load_plant(real_dir / f"{kind}.yaml")
    rng = np.random.default_rng(seed)
    ss = random_collocated_modal(rng, n // 2, PORTS.get(n, 8), omega_range=(10.0, 1e4), zeta_range=(1e-3, 0.05))
    if kind == "dense":
        Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
        ss = StateSpace(Q.T @ ss.A @ Q, Q.T @ ss.B, ss.C @ Q, ss.D.copy())
    return Plant(name=f"{kind}_{n}", ss=ss)


def _yardstick(M: np.ndarray) -> tuple[float, float]:
    """(seconds for np.linalg.eigvals(M) with one BLAS thread, as certify runs; with numpy's default threads)."""
    from higs_cli.ni.core import one_blas_thread

    out = []
    for limit in (True, False):
        t = time.perf_counter()
        if limit:
            with one_blas_thread():
                np.linalg.eigvals(M)
        else:
            np.linalg.eigvals(M)
        out.append(time.perf_counter() - t)
    return out[0], out[1]


def child(kind: str, n: int, seed: int, real_dir: Path) -> dict:
    warnings.filterwarnings("ignore")
    from higs_cli.lti.models import random_collocated_modal
    from higs_cli.ni import certify
    from higs_cli.plant import Plant

    t = time.perf_counter()
    plant = _plant(kind, n, seed, real_dir)
    t_load = time.perf_counter() - t
    # warm-up, not timed: imports (scipy, numba; scipy.optimize for the band edges) and the kernel cache
    # load of the frequency solves
    import scipy.optimize  # noqa: F401

    certify(Plant(name="warm-up", ss=random_collocated_modal(np.random.default_rng(0), 40, 1)))
    n = plant.ss.n_states
    M = np.random.default_rng(seed).normal(size=(n, n))
    y1, ymt = _yardstick(M)
    t, c = time.perf_counter(), time.process_time()
    r = certify(plant)
    t_cert, c_cert = time.perf_counter() - t, time.process_time() - c
    y1b, ymtb = _yardstick(M)  # once more after certify: the smaller of the two is the yardstick
    y1, ymt = min(y1, y1b), min(ymt, ymtb)
    tm = r.timings_s
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: kB
    how = next((ch.detail.split(" candidate")[0].split(" ", 1)[1] for ch in r.checks if ch.name.startswith("j(G - G*)")),
               "")
    return {"kind": kind, "n": n, "m": plant.shape[1], "load_s": t_load, "structural_s": tm.get("structural", 0.0),
            "frequency_s": tm.get("frequency", 0.0), "lmi_s": tm.get("lmi", 0.0), "certify_s": t_cert,
            "certify_cpu_s": c_cert, "yardstick_s": y1, "ratio": t_cert / y1, "yardstick_mt_s": ymt,
            "ratio_mt": t_cert / ymt, "peak_rss_mb": rss,
            "verdict": r.verdict, "candidates": how.split(" (")[0], "evidence": _evidence(r)}


def _fit(rows: list[dict]) -> str:
    if len(rows) < 2:
        return ""
    n = np.log([r["n"] for r in rows])
    t = np.log([r["certify_s"] for r in rows])
    k_all = np.polyfit(n, t, 1)[0]
    k_last = (t[-1] - t[-2]) / (n[-1] - n[-2])
    return (f"growth exponent of the certify time: {k_all:.2f} (fit over n = {rows[0]['n']}..{rows[-1]['n']}), "
            f"{k_last:.2f} between n = {rows[-2]['n']} and {rows[-1]['n']}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="*", default=[100, 200, 400, 800, 1600])
    ap.add_argument("--kinds", nargs="*", default=["modal", "dense"])
    ap.add_argument("--real", nargs="*", default=list(REAL), help="real models (file stems) to certify")
    ap.add_argument("--real-dir", type=Path, default=REAL_DIR)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--child", nargs=2, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        print(json.dumps(child(args.child[0], int(args.child[1]), args.seed, args.real_dir)))
        return
    cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                if ln.startswith("model name")), "?") if Path("/proc/cpuinfo").exists() else "?"
    print(f"# CPU: {cpu}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start")
    cols = ["kind", "n", "m", "certify_s", "certify_cpu_s", "yardstick_s", "ratio", "yardstick_mt_s", "ratio_mt",
            "peak_rss_mb", "structural_s",
            "frequency_s", "lmi_s", "verdict", "candidates", "evidence"]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    jobs = [(k, n) for k in args.kinds for n in args.sizes]
    if args.real:
        if not args.real_dir.is_dir():
            print(f"# real models: {args.real_dir} not found (give --real-dir)")
        else:
            jobs += [(name, 0) for name in args.real]
    rows: dict[str, list[dict]] = {}
    for kind, n in jobs:
        out = subprocess.run([sys.executable, __file__, "--child", kind, str(n), "--seed", str(args.seed),
                              "--real-dir", str(args.real_dir)], capture_output=True, text=True)
        if out.returncode != 0:
            print(f"| {kind} | {n} | failed: {out.stderr.strip().splitlines()[-1] if out.stderr.strip() else out.returncode} |")
            continue
        row = json.loads(out.stdout.strip().splitlines()[-1])
        rows.setdefault(kind, []).append(row)
        print("| " + " | ".join(f"{row[c]:.3g}" if isinstance(row[c], float) else str(row[c]) for c in cols) + " |",
              flush=True)
    for kind in args.kinds:
        if kind in rows:
            print(f"# {kind}: {_fit(rows[kind])}")
    print(f"# load average {os.getloadavg()[0]:.1f} at end")


if __name__ == "__main__":
    main()
