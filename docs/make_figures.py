"""Regenerate every plot the tool writes, on the bundled MEMS plant, into one folder.

Run: python docs/make_figures.py [OUT] [--quick]   (default OUT: figures/; --quick fixes omega_h in
the design run, so no sweep plot, in seconds instead of minutes). Each command runs as a user
would type it (the installed `higs`), so the figures are exactly what the reports contain.
Review them by eye after any change to a report writer (issue 14: a panel must show what its
title states).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

PLANT, PAPER = "mems_2dof", "mems_2dof_paper"


def runs(out: Path, quick: bool) -> list[tuple[str, list[str]]]:
    design = ["design", PLANT, "-q", "--report", str(out / "design")]
    if quick:
        design += ["--omega-h", "6400,6650"]
    return [
        ("certify", ["certify", PLANT, "--report", str(out / "certify")]),
        ("certify loop", ["certify", PLANT, "--controller", PAPER, "--report", str(out / "certify_loop")]),
        ("design", design),
        ("simulate discrete", ["simulate", PLANT, "--controller", PAPER, "--report", str(out / "simulate")]),
        ("simulate continuous", ["simulate", PLANT, "--controller", PAPER, "--engine", "continuous",
                                 "--report", str(out / "simulate_continuous")]),
        ("simulate chirp", ["simulate", PLANT, "--controller", PAPER, "--scenario", "chirp",
                            "--report", str(out / "simulate_chirp")]),
        ("freq open loop", ["freq", PLANT, "--report", str(out / "freq_open_loop")]),
        ("freq continuous", ["freq", PLANT, "--controller", PAPER, "--engine", "continuous",
                             "--report", str(out / "freq")]),
        ("freq discrete", ["freq", PLANT, "--controller", PAPER, "--engine", "discrete",
                           "--report", str(out / "freq_discrete")]),
        ("df", ["df", "--k-h", "0.5617", "--omega-h", "11516", "--plot", str(out / "df" / "df.png")]),
    ]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", nargs="?", default="figures")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "df").mkdir(exist_ok=True)
    exe = shutil.which("higs")
    base = [exe] if exe else [sys.executable, "-m", "higs_cli"]
    with tempfile.TemporaryDirectory() as tmp:
        for label, cmd in runs(out, args.quick):
            res = subprocess.run(base + cmd, capture_output=True, text=True, cwd=tmp)
            status = "ok" if res.returncode in (0, 1) else f"FAILED ({res.returncode}): {res.stderr.strip()[:200]}"
            print(f"{label:22s} {status}")
    for png in sorted(out.rglob("*.png")):
        print(png)


if __name__ == "__main__":
    main()
