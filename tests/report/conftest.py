"""Every command's report, plots and CSV, made once through the CLI with names a careless or hostile
user could type: mathtext that matplotlib cannot parse (``$\\undefinedcommand$``, ``$\\frac{1}$``),
``\\``, ``_``, ``^``, ``{}``, Markdown and HTML markup, and an output name holding a comma and a
newline. Small, fast inputs: two decoupled collocated modes at 200 and 300 Hz (an NI plant).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

BAD_MATH = [r"$\undefinedcommand$", r"$\frac{1}$"]
PLANT_NAME = r"P $\undefinedcommand$ $\frac{1}$ a_b^c{d} \x <b>bold</b> | *em*"
OUTPUTS = [r"o1 $\undefinedcommand$ y_1^{2}", "o2, $\\frac{1}$\nsecond line"]
INPUTS = [r"i1 $\frac{1}$", r"i2_{\alpha}"]
SISO_NAME = r"S $\frac{1}$ \alpha_1"
FRD_NAME = r"F $\frac{1}$ <i>x</i> | *y*"
CTRL_NAME = r"C $\frac{1}$"
DATA_FILE = r"m_{1}^$\frac{1}$ *x*.csv"  # the fit report is titled by its data file
WN = 2 * np.pi * 200.0


def _q(s: str) -> str:
    return json.dumps(s)  # a JSON string is a YAML double-quoted scalar


@dataclass(frozen=True)
class Case:
    """One command run: its arguments, the folder it writes and the PNGs that folder must hold."""

    args: tuple[str, ...]
    folder: str
    pngs: tuple[str, ...]
    html: bool = True


CASES = {
    "certify": Case(("certify", "{P}", "--report", "{out}"), "certify", ("ni_eigenvalues.png", "singular_values.png")),
    "certify-frd": Case(("certify", "{F}", "--report", "{out}"), "certify-frd",
                        ("ni_eigenvalues.png", "singular_values.png")),
    "loop": Case(("certify", "{S}", "--controller", "{K}", "--engine", "continuous", "--report", "{out}"), "loop",
                 ("he_z.png", "popov.png")),
    "design": Case(("design", "{P}", "--duration", "0.02", "--grid-points", "5", "--compare", "{C}",
                    "-o", "{dir}/designed.yaml", "--report", "{out}"), "design", ("sweep.png", "response.png")),
    "simulate": Case(("simulate", "{P}", "--controller", "{C}", "--duration", "0.01", "--out", "{out}"), "simulate",
                     ("response.png",)),
    "freq": Case(("freq", "{P}", "--controller", "{C}", "--report", "{out}"), "freq",
                 ("bode.png", "bode_offdiag.png", "eigenloci.png")),
    "freq-open": Case(("freq", "{P}", "--report", "{out}"), "freq-open", ("bode.png",)),
    "fit": Case(("fit", "{F}", "--modes", "1", "-o", "{dir}/fitted.yaml", "--report", "{out}"), "fit",
                ("bode.png", "misfit.png")),
    "df": Case(("df", "--k-h", "0.5", "--omega-h", "600", "--sample-rate-hz", "80000", "--plot", "{out}/df.png"), "df",
               ("df.png",), html=False),
}


def _write_inputs(d: Path) -> dict[str, str]:
    A = [[0, 1, 0, 0], [-WN ** 2, -0.04 * WN, 0, 0], [0, 0, 0, 1], [0, 0, -(1.5 * WN) ** 2, -0.06 * WN]]
    B = [[0, 0], [WN ** 2, 0], [0, 0], [0, (1.5 * WN) ** 2]]
    C = [[1, 0, 0, 0], [0, 0, 1, 0]]
    (d / "p.yaml").write_text(f"name: {_q(PLANT_NAME)}\nstate_space:\n  A: {A}\n  B: {B}\n  C: {C}\n"
                              f"inputs: [{', '.join(map(_q, INPUTS))}]\noutputs: [{', '.join(map(_q, OUTPUTS))}]\n"
                              "implementation: {sample_rate_hz: 20000}\n")
    (d / "s.yaml").write_text(f"name: {_q(SISO_NAME)}\nstate_space:\n  A: {[r[:2] for r in A[:2]]}\n  B: [[0], [{WN ** 2}]]\n"
                              f"  C: [[1, 0]]\ninputs: [{_q(INPUTS[0])}]\noutputs: [{_q(OUTPUTS[0])}]\n")
    (d / "c.yaml").write_text(f"name: {_q(CTRL_NAME)}\ncontroller: {{type: multi_higs, k_h: [0.5, 0.5], "
                              "omega_h: [600, 900]}\n")
    (d / "k.yaml").write_text(f"name: {_q(CTRL_NAME)}\ncontroller: {{type: higs, k_h: 0.5, omega_h: 600}}\n")
    f = np.geomspace(20.0, 2000.0, 200)
    s = 2j * np.pi * f
    G = WN ** 2 / (s * s + 0.04 * WN * s + WN ** 2)  # the first mode alone, as measured data
    np.savetxt(d / DATA_FILE, np.column_stack([f, G.real, G.imag]), delimiter=",",
               header="frequency,G11_re,G11_im", comments="")
    (d / "f.yaml").write_text(f"name: {_q(FRD_NAME)}\nfrd: {{file: {_q(DATA_FILE)}, frequency_unit: Hz}}\n"
                              f"inputs: [{_q(INPUTS[1])}]\noutputs: [{_q(OUTPUTS[0])}]\n")
    return {k: str(d / f"{k.lower()}.yaml") for k in ("P", "S", "C", "K", "F")} | {"dir": str(d)}


@dataclass(frozen=True)
class Run:
    case: Case
    folder: Path
    returncode: int
    stderr: str


@pytest.fixture(scope="session")
def reports(tmp_path_factory) -> dict[str, Run]:
    """Every case run once through ``python -m higs_cli`` (a hang fails at the timeout, not forever)."""
    d = tmp_path_factory.mktemp("reports")
    files = _write_inputs(d)
    runs = {}
    for key, case in CASES.items():
        out = d / case.folder
        if not case.html:
            out.mkdir()
        args = [a.format(out=out, **files) for a in case.args]
        try:
            p = subprocess.run([sys.executable, "-m", "higs_cli", *args], capture_output=True, text=True, timeout=400,
                               cwd=d, env={**os.environ, "COLUMNS": "200"})
            runs[key] = Run(case, out, p.returncode, p.stderr)
        except subprocess.TimeoutExpired:
            runs[key] = Run(case, out, -1, "timed out after 400 s")
    return runs
