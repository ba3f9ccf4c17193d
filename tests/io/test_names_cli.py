"""Issue 10, group 2 at the CLI: a name from a file reaches the terminal as typed, never as markup
or as control characters, in every command that prints one.

The plant, its channels and the controller are named with rich markup, an emoji code, a CSI and
an OSC terminal sequence, CR, LF, BEL, NUL and ``*/``. The expected text is computed independently
of the code under test: Python's own ``repr`` escapes of each control character (what a reader of
the log sees), with the markup and emoji code left exactly as typed.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from higs_cli.cli.app import app

HOSTILE = "[bold red]x[/]\x1b[31m\x1b]0;T\x07\r\n\x00:smile:[link=http://e]L[/link]*/z"
# the name as a log shows it: each control character as Python's repr escape, everything else as typed
SHOWN = "".join(repr(c)[1:-1] if ord(c) < 32 else c for c in HOSTILE)
# the raw bytes that must never reach stdout/stderr: every C0 control character but newline
RAW = re.compile(r"[\x00-\x09\x0b-\x1f\x7f]")
WN = 2 * np.pi * 200.0  # two decoupled collocated modes (200 Hz and 300 Hz): an NI plant, fast runs


def _yaml_str(s: str) -> str:
    return json.dumps(s)  # a JSON string is a YAML double-quoted scalar (\u escapes)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("names")
    A = [[0, 1, 0, 0], [-WN ** 2, -0.04 * WN, 0, 0], [0, 0, 0, 1], [0, 0, -(1.5 * WN) ** 2, -0.06 * WN]]
    B = [[0, 0], [WN ** 2, 0], [0, 0], [0, (1.5 * WN) ** 2]]
    C = [[1, 0, 0, 0], [0, 0, 1, 0]]
    plant = d / "p.yaml"
    plant.write_text(f"name: {_yaml_str('P' + HOSTILE)}\nstate_space:\n  A: {A}\n  B: {B}\n  C: {C}\n"
                     f"inputs: [{_yaml_str('i1' + HOSTILE)}, i2]\noutputs: [{_yaml_str('o1' + HOSTILE)}, "
                     f"{_yaml_str('o2' + HOSTILE)}]\nimplementation: {{sample_rate_hz: 20000}}\n")
    ctrl = d / "c.yaml"
    ctrl.write_text(f"name: {_yaml_str('C' + HOSTILE)}\n"
                    "controller: {type: multi_higs, k_h: [0.5, 0.5], omega_h: [600, 900]}\n")
    f = np.geomspace(20.0, 2000.0, 200)
    s = 2j * np.pi * f
    G = WN ** 2 / (s * s + 0.04 * WN * s + WN ** 2)  # the first mode alone, as measured data
    np.savetxt(d / "m.csv", np.column_stack([f, G.real, G.imag]), delimiter=",",
               header="frequency,G11_re,G11_im", comments="")
    frd = d / "f.yaml"
    frd.write_text(f"name: {_yaml_str('F' + HOSTILE)}\nfrd: {{file: m.csv, frequency_unit: Hz}}\n")
    lib = d / "lib"
    lib.mkdir()
    (lib / "p.yaml").write_text(plant.read_text())
    (lib / "[red]q\x1b]0;T\x07.yaml").write_text("name: q\nstate_space: {A: [[1]]}\n")  # a hostile FILE name
    return {"P": str(plant), "C": str(ctrl), "F": str(frd), "lib": str(lib), "dir": d}


CASES = {  # command -> (arguments, names it must show)
    "certify": (["certify", "{P}"], ["P"]),
    "certify-frd": (["certify", "{F}"], ["F"]),
    "certify-loop": (["certify", "{P}", "--controller", "{C}"], ["P", "C"]),
    "design": (["design", "{P}", "--duration", "0.02", "--grid-points", "5"], ["P"]),
    "simulate": (["simulate", "{P}", "--controller", "{C}", "--duration", "0.01"], ["o1", "o2"]),
    "freq-continuous": (["freq", "{P}", "--controller", "{C}", "--engine", "continuous"], ["P", "o1", "o2"]),
    "freq-sampled": (["freq", "{P}", "--controller", "{C}", "--engine", "discrete"], ["P", "o1", "o2"]),
    "freq-open": (["freq", "{P}"], ["P", "o1", "o2"]),
    "fit": (["fit", "{F}", "--modes", "1"], ["F"]),
    "batch": (["batch", "{lib}", "--results", "{dir}/r.jsonl"], ["P", "[red]q\\x1b]0;T\\x07"]),
    "codegen": (["codegen", "{C}", "--out", "{dir}/cg", "--plant", "{P}"], []),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_names_reach_the_terminal_as_typed(files, case):
    args, names = CASES[case]
    r = CliRunner().invoke(app, [a.format(**files) for a in args])
    out = r.stdout + r.stderr
    assert r.exit_code in (0, 1) and "Traceback" not in out, out
    assert not RAW.findall(out), sorted(set(RAW.findall(out)))
    for prefix in names:
        shown = prefix if prefix.startswith("[red]") else prefix + SHOWN
        assert shown in out, (shown, out)


def test_generated_c_keeps_names_inside_one_comment_line(files):
    r = CliRunner().invoke(app, ["codegen", files["C"], "--out", f"{files['dir']}/cg2",
                                                 "--plant", files["P"]])
    assert r.exit_code == 0, r.stdout + r.stderr
    for src in (files["dir"] / "cg2").glob("*.c"):
        text = src.read_text()
        assert not RAW.findall(text)
        line = next((ln for ln in text.splitlines() if "Plant: P" in ln), None)
        if line is not None:  # the harness names its plant: one line, still inside the comment
            assert "[bold red]x[/]" in line and "*/z" not in line
            head = text[: text.index(line)]
            assert head.count("/*") == head.count("*/") + 1  # the comment that holds it is open
