"""`higs codegen` from the command line: files, one-line errors (exit 2), atomic writes."""

from __future__ import annotations

import hashlib
import shutil
import subprocess

import pytest
from cbuild import CFLAGS, cc
from typer.testing import CliRunner

from higs_cli.cli.app import app
from higs_cli.data import bundled

runner = CliRunner()


def _run(*args):
    return runner.invoke(app, ["codegen", *map(str, args)])


def test_writes_all_files_atomically(tmp_path, monkeypatch):
    import higs_cli.io.atomic as atomic

    written = []
    real_write = atomic.write_bytes
    monkeypatch.setattr(atomic, "write_bytes", lambda path, data: written.append(path.name) or real_write(path, data))
    res = _run("mems_2dof_paper", "--plant", "mems_2dof", "--out", tmp_path, "--prefix", "mems", "--simulink")
    assert res.exit_code == 0, res.output
    names = {"mems.h", "mems.c", "mems_loop_test.c", "mems_sfun.c", "README.md"}
    assert set(written) == names and {p.name for p in tmp_path.iterdir()} == names
    sha = hashlib.sha256(bundled("mems_2dof_paper", "controller").read_bytes()).hexdigest()
    assert sha in (tmp_path / "mems.h").read_text() and sha in (tmp_path / "mems.c").read_text()
    readme = (tmp_path / "README.md").read_text()
    assert "C Caller" in readme and "cc -std=c11 -O2 -ffp-contract=off" in readme


def test_float_reports_deviation(tmp_path):
    res = _run("mems_2dof_paper", "--plant", "mems_2dof", "--out", tmp_path, "--real", "float")
    assert res.exit_code == 0, res.output
    assert "single precision on the pulse scenario" in res.output
    assert "typedef float higs_ctrl_real;" in (tmp_path / "higs_ctrl.h").read_text()
    assert "Single precision" in (tmp_path / "README.md").read_text()


def _one_line_exit_2(res, *words):
    assert res.exit_code == 2, res.output
    lines = [line for line in res.output.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in res.output, res.output
    for w in words:
        assert w in lines[0]


@pytest.mark.parametrize("prefix", ["9lives", "int", "a-b", "__x", "_Foo", ""])
def test_bad_prefix(tmp_path, prefix):
    _one_line_exit_2(_run("mems_2dof_paper", "--out", tmp_path / "o", "--prefix", prefix), "--prefix")
    assert not (tmp_path / "o").exists()


def test_out_is_a_file(tmp_path):
    f = tmp_path / "file.txt"
    f.write_text("x")
    _one_line_exit_2(_run("mems_2dof_paper", "--out", f), "--out", "not a folder")
    assert f.read_text() == "x"


@pytest.mark.parametrize("body, field", [
    ("controller:\n  type: cascade_higs\n  k_h: [1.0, 5.0]\n  omega_h: [100.0, 10.0]\n"
     "implementation:\n  sample_rate_hz: 1000\n", "controller.omega_h"),        # NNI condition violated
    ("controller:\n  type: multi_higs\n  k_h: [1.0, -2.0]\n  omega_h: [1.0, 1.0]\n", "controller.k_h[1]"),
    ("controller:\n  type: higs\n  k_h: 1.0\n  omega_h: 10.0\n", "implementation.sample_rate_hz"),
])
def test_bad_controller_file(tmp_path, body, field):
    path = tmp_path / "c.yaml"
    path.write_text(body)
    _one_line_exit_2(_run(path, "--out", tmp_path / "o"), str(path), field)
    assert not (tmp_path / "o").exists()


def test_controller_does_not_fit_plant(tmp_path):
    _one_line_exit_2(_run("mems_2dof_paper", "--plant", "chain2_collocated", "--out", tmp_path / "o"), "k_h")


def test_generated_code_is_strict_c99_without_libm_or_globals(tmp_path):
    res = _run("mems_2dof_paper", "--plant", "mems_2dof", "--out", tmp_path, "--prefix", "mems")
    assert res.exit_code == 0, res.output
    obj = tmp_path / "mems.o"
    for std in ("-std=c99", "-std=c11"):
        flags = [f if not f.startswith("-std") else std for f in CFLAGS]
        subprocess.run([cc(), *flags, "-c", str(tmp_path / "mems.c"), "-o", str(obj)], check=True)
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm")
    syms = subprocess.run([nm, str(obj)], check=True, capture_output=True, text=True).stdout.split("\n")
    kinds = [tuple(line.split()[-2:]) for line in syms if len(line.split()) >= 2]
    assert not [k for k, _ in kinds if k == "U"], syms                 # calls nothing: no libm, no libc
    assert not [k for k, _ in kinds if k in "DdBbCGSs"], syms          # no writable data, only r/R and code
    assert {n for k, n in kinds if k == "T"} == {"mems_init", "mems_reset", "mems_step", "mems_state_size"}


SIMSTRUC_STUB = """
#include <stddef.h>
typedef double real_T; typedef int int_T; typedef struct SimStruct_tag SimStruct;
typedef const void *const *InputPtrsType;
enum { SS_DOUBLE, SS_SINGLE };
#define SS_OPTION_EXCEPTION_FREE_CODE 1
#define SS_OPTION_DISALLOW_CONSTANT_SAMPLE_TIME 2
int ssGetNumSFcnParams(SimStruct *); int ssGetSFcnParamsCount(SimStruct *);
void ssSetNumSFcnParams(SimStruct *, int); void ssSetNumContStates(SimStruct *, int);
void ssSetNumDiscStates(SimStruct *, int); int ssSetNumInputPorts(SimStruct *, int);
int ssSetNumOutputPorts(SimStruct *, int); void ssSetInputPortWidth(SimStruct *, int, int);
void ssSetOutputPortWidth(SimStruct *, int, int); void ssSetInputPortDataType(SimStruct *, int, int);
void ssSetOutputPortDataType(SimStruct *, int, int); void ssSetInputPortDirectFeedThrough(SimStruct *, int, int);
void ssSetNumSampleTimes(SimStruct *, int); void ssSetNumDWork(SimStruct *, int);
void ssSetDWorkWidth(SimStruct *, int, int); void ssSetDWorkDataType(SimStruct *, int, int);
void ssSetOptions(SimStruct *, unsigned); void ssSetSampleTime(SimStruct *, int, double);
void ssSetOffsetTime(SimStruct *, int, double); void *ssGetDWork(SimStruct *, int);
void *ssGetOutputPortSignal(SimStruct *, int); InputPtrsType ssGetInputPortSignalPtrs(SimStruct *, int);
int ssIsSampleHit(SimStruct *, int, int_T);
"""


@pytest.mark.parametrize("extra, delay", [([], 0), (["--real", "float"], 0), ([], 2)])
def test_sfunction_compiles_against_a_simstruc_stub(tmp_path, extra, delay):
    # no MATLAB here: a stub declaring the SimStruct API checks the wrapper's C (names, types, syntax)
    ctrl = tmp_path / "c.yaml"
    ctrl.write_text(bundled("mems_2dof_paper", "controller").read_text().replace("delay_samples: 0",
                                                                                f"delay_samples: {delay}"))
    res = _run(ctrl, "--out", tmp_path, "--prefix", "mems", "--simulink", *extra)
    assert ("MDL_UPDATE" in (tmp_path / "mems_sfun.c").read_text()) == (delay > 0)
    assert res.exit_code == 0, res.output
    (tmp_path / "simstruc.h").write_text(SIMSTRUC_STUB)
    (tmp_path / "cg_sfun.h").write_text("/* stub */\n")
    flags = [f for f in CFLAGS if f != "-pedantic"] + ["-Wno-unused-function"]
    subprocess.run([cc(), *flags, "-I", str(tmp_path), "-c", str(tmp_path / "mems_sfun.c"), "-o",
                    str(tmp_path / "s.o")], check=True)
