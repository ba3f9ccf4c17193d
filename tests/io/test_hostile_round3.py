"""Issue 24, hostile inputs round three, through the CLI: batch timeouts, continuous-engine input
budgets, messages that name their file and field, sparse and descriptor MAT files.

Every case ends in one stderr line (exit 2) or the right result (exit 0/1), never a traceback.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from higs_cli.data import configs_dir, plants_dir

CTRL = configs_dir() / "mems_2dof_paper.yaml"
from tests.conftest import REAL_MODELS  # noqa: E402


def higs(*args, cwd, timeout=600):
    return subprocess.run([sys.executable, "-m", "higs_cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)


def one_line(r, code: int = 2) -> str:
    """The single stderr line of a clean refusal, with its exit code."""
    lines = r.stderr.strip().splitlines()
    assert r.returncode == code, r.stderr
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    return lines[0]


def modal(n_modes: int, ports: int, seed: int):
    """A random collocated modal plant (strictly NI by construction) as dense A, B, C."""
    from higs_cli.lti.models import random_collocated_modal

    ss = random_collocated_modal(np.random.default_rng(seed), n_modes, ports, omega_range=(10, 1e4),
                                 zeta_range=(0.01, 0.05))
    return np.asarray(ss.A), np.asarray(ss.B), np.asarray(ss.C)


# ---------------------------------------------------------------- batch timeouts
def test_batch_plant_past_its_timeout_is_a_timed_out_error_row_and_exit_1(tmp_path):
    """A plant that is slow in its own work (a 1400-state dense realization: certify takes minutes)
    becomes an error row `timed out`, the run exits 1; the fast plants beside it, which wait in the
    queue and start after it, pass (their clock starts when their worker takes them)."""
    from scipy.io import savemat

    lib = tmp_path / "lib"
    lib.mkdir()
    A, B, C = modal(700, 1, seed=1)
    Q, _ = np.linalg.qr(np.random.default_rng(2).standard_normal((A.shape[0],) * 2))
    savemat(lib / "slow.mat", {"A": Q @ A @ Q.T, "B": Q @ B, "C": C @ Q.T})  # dense: no modal shortcut
    (lib / "slow.yaml").write_text("name: slow\nstate_space: {file: slow.mat}\n")
    fast = ("chain2_collocated", "undamped_oscillator", "velocity_output")
    for name in fast:
        (lib / f"{name}.yaml").write_bytes((plants_dir() / f"{name}.yaml").read_bytes())
    timeout = 4
    r = higs("batch", lib, "--jobs", 2, "--timeout-per-plant", timeout, "--json", tmp_path / "out.json", "-q",
             cwd=tmp_path)
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    rows = {p["name"] or Path(p["plant_file"]).stem: p for p in json.loads((tmp_path / "out.json").read_text())["plants"]}
    slow = rows["slow"]
    assert slow["status"] == "error" and slow["verdict"] is None, slow
    assert slow["error"].startswith(f"timed out after {timeout} s in certify (--timeout-per-plant)"), slow["error"]
    assert timeout <= slow["seconds"] < timeout + 30
    for name in fast:
        assert rows[name]["status"] == "pass", rows[name]   # its verdict matched its expectation
        assert rows[name]["verdict"] == (rows[name]["expected_verdict"] or "strictly_ni")


# ---------------------------------------------------------------- continuous engine: input budgets
@pytest.mark.parametrize("args, option", [
    (("--frequency-hz", "1e9"), "--pulse-hz"),                      # the case: 4e8 pulse edges
    (("--scenario", "chirp", "--f1-hz", "1e8"), "--f1-hz"),          # 6e8 interpolation knots
    (("--scenario", "sine", "--pulse-hz", "1e7"), "--pulse-hz"),     # 4e6 zero crossings: past the Zeno cap
])
def test_continuous_engine_refuses_a_huge_input_frequency_before_the_run(tmp_path, args, option):
    r = higs("simulate", "mems_2dof", "--controller", "mems_2dof_paper", "--engine", "continuous", *args,
             cwd=tmp_path, timeout=120)
    line = one_line(r)
    assert line.startswith(f"higs: command line: {option}: the continuous engine"), line
    assert "the largest accepted value is" in line


def test_continuous_input_segments_match_the_engine(tmp_path):
    """The closed-form segment count the budget uses equals what the engine builds (small cases)."""
    from higs_cli.sim.continuous_budget import continuous_input_work
    from higs_cli.sim.continuous_model import build_exo
    from higs_cli.sim.scenarios import Scenario

    for sc in (Scenario(kind="pulse", duration_s=0.2, frequency_hz=37.0, duty=0.3, start_s=0.013),
               Scenario(kind="pulse", duration_s=0.25, frequency_hz=1000.0),
               Scenario(kind="chirp", duration_s=0.1, frequency_hz=5.0, f1_hz=400.0)):
        segments, _ = continuous_input_work(sc)
        built = len(build_exo(sc, 2).segments)
        assert built <= segments <= built + 3, (sc, segments, built)


def test_continuous_engine_refuses_an_input_file_with_too_many_rows(tmp_path):
    from higs_cli.sim.continuous_budget import MAX_CONTINUOUS_SEGMENTS

    t = np.linspace(0.0, 0.2, MAX_CONTINUOUS_SEGMENTS + 10)
    w = 0.1 * np.sin(2 * np.pi * 50 * t)
    np.savetxt(tmp_path / "w.csv", np.c_[t, w, w], delimiter=",", header="t,w1,w2", comments="")
    r = higs("simulate", "mems_2dof", "--controller", "mems_2dof_paper", "--engine", "continuous",
             "--scenario", "file", "--input-file", tmp_path / "w.csv", cwd=tmp_path, timeout=120)
    assert one_line(r).startswith("higs: command line: --input-file: the continuous engine needs one input segment")


# ---------------------------------------------------------------- messages name file and field
def _controller(tmp_path: Path, old: str, new: str) -> Path:
    text = CTRL.read_text()
    assert old in text
    path = tmp_path / "ctrl.yaml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize("engine", ["discrete", "continuous"])
def test_output_limit_count_names_the_controller_file(tmp_path, engine):
    ctrl = _controller(tmp_path, "output_limit: null", "output_limit: [1, 2, 3]")
    r = higs("simulate", "mems_2dof", "--controller", ctrl, "--engine", engine, cwd=tmp_path)
    line = one_line(r)
    assert line == f"higs: {ctrl}: implementation.output_limit: expected 1 or 2 values (one per plant channel), got 3"


def test_huge_gain_on_the_continuous_engine_is_our_own_message(tmp_path):
    ctrl = _controller(tmp_path, "k_h: [0.5617, 0.6003]", "k_h: [1e300, 0.6003]")
    r = higs("simulate", "mems_2dof", "--controller", ctrl, "--engine", "continuous", cwd=tmp_path)
    line = one_line(r)
    assert line.startswith(f"higs: {ctrl}: controller.k_h: expected gains whose continuous-time loop matrices are finite")
    assert "Array must not" not in line and "NaN" not in line


# ---------------------------------------------------------------- MAT files: sparse, descriptor E
def _write_mat(folder: Path, stem: str, mats: dict, sparse: bool) -> Path:
    import scipy.sparse as sp
    from scipy.io import savemat

    folder.mkdir(parents=True, exist_ok=True)
    savemat(folder / f"{stem}.mat", {k: sp.csc_matrix(v) if sparse else v for k, v in mats.items()})
    (folder / f"{stem}.yaml").write_text(f"name: {stem}\nstate_space: {{file: {stem}.mat}}\n")
    return folder / f"{stem}.yaml"


def _certify(plant: Path, cwd: Path) -> tuple[int, dict]:
    out = cwd / f"{plant.stem}-{plant.parent.name}.json"
    r = higs("certify", plant, "--json", out, cwd=cwd)
    assert r.returncode in (0, 1), r.stderr
    assert "Traceback" not in r.stderr
    return r.returncode, json.loads(out.read_text())


def test_sparse_mat_file_reads_as_the_dense_matrix_it_is(tmp_path):
    """A, B, C stored sparse (as MATLAB saves sparse matrices) give the verdict of the dense file;
    the matrices are the same numbers, so the results agree in every reported value."""
    A, B, C = modal(6, 2, seed=3)
    dense = _write_mat(tmp_path / "dense", "m", {"A": A, "B": B, "C": C}, sparse=False)
    sparse = _write_mat(tmp_path / "sparse", "m", {"A": A, "B": B, "C": C}, sparse=True)
    from scipy.io import loadmat, whosmat

    assert {cls for _n, _s, cls in whosmat(sparse.with_suffix(".mat"))} == {"sparse"}
    import scipy.sparse as spm

    assert spm.issparse(loadmat(sparse.with_suffix(".mat"))["A"])
    (code_d, res_d), (code_s, res_s) = _certify(dense, tmp_path), _certify(sparse, tmp_path)
    assert code_d == code_s == 0
    assert res_d["verdict"] == res_s["verdict"] == "strictly_ni"
    assert res_d["dc_gain"] == res_s["dc_gain"]


SMALL_REAL = ("msd_pos", "msd_vel", "lf10", "lf10_chol", "building", "building_pos")  # 6 to 48 states


@pytest.mark.skipif(not REAL_MODELS.is_dir(), reason="../shared/real_models is not here")
@pytest.mark.parametrize("stem", SMALL_REAL)
def test_real_models_saved_sparse_keep_their_dense_verdict(tmp_path, stem):
    from scipy.io import loadmat

    src = REAL_MODELS / f"{stem}.yaml"
    d = loadmat(REAL_MODELS / f"{stem}.mat")
    mats = {k: np.asarray(d[k], float) for k in ("A", "B", "C", "D") if k in d and np.asarray(d[k]).size}
    sparse = _write_mat(tmp_path / "sparse", stem, mats, sparse=True)
    (code_d, res_d), (code_s, res_s) = _certify(src, tmp_path), _certify(sparse, tmp_path)
    assert (code_s, res_s["verdict"]) == (code_d, res_d["verdict"])


@pytest.mark.parametrize("sparse", [False, True])
def test_invertible_descriptor_E_is_applied_and_said(tmp_path, sparse):
    """E x' = A_E x + B_E u with A_E = E A, B_E = E B is the plant (A, B, C): same verdict and DC
    gain as the explicit file, and a note saying E was applied."""
    A, B, C = modal(5, 1, seed=4)
    rng = np.random.default_rng(5)
    E = np.eye(A.shape[0]) + 0.3 * rng.standard_normal(A.shape)   # well conditioned, not diagonal
    plain = _write_mat(tmp_path / "plain", "p", {"A": A, "B": B, "C": C}, sparse=False)
    desc = _write_mat(tmp_path / "desc", "p", {"A": E @ A, "B": E @ B, "C": C, "E": E}, sparse=sparse)
    (code_p, res_p), (code_e, res_e) = _certify(plain, tmp_path), _certify(desc, tmp_path)
    assert code_p == code_e == 0 and res_p["verdict"] == res_e["verdict"] == "strictly_ni"
    np.testing.assert_allclose(res_e["dc_gain"], res_p["dc_gain"], rtol=1e-9)
    assert any(n.startswith("descriptor matrix E of the MAT file applied") for n in res_e["notes"])
    assert not any("descriptor" in n for n in res_p["notes"])
    r = higs("certify", desc, cwd=tmp_path)
    assert "note: descriptor matrix E of the MAT file applied: A := E^-1 A, B := E^-1 B" in r.stdout
    r = higs("batch", desc, "--jobs", 0, "-q", "--json", tmp_path / "b.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    row, = json.loads((tmp_path / "b.json").read_text())["plants"]
    assert row["verdict"] == "strictly_ni" and row["notes"] == [n for n in res_e["notes"] if n.startswith("descriptor")]


def test_diagonal_descriptor_E_divides_the_rows(tmp_path):
    """A diagonal E (masses) is applied by exact row division: the DC gain is the explicit plant's."""
    A, B, C = modal(4, 1, seed=6)
    e = np.array([2.0, 0.5, 4.0, 1.0, 8.0, 0.25, 1.0, 2.0])
    plain = _write_mat(tmp_path / "plain", "p", {"A": A, "B": B, "C": C}, sparse=False)
    desc = _write_mat(tmp_path / "desc", "p", {"A": e[:, None] * A, "B": e[:, None] * B, "C": C, "E": np.diag(e)},
                      sparse=True)
    (_c, res_p), (_c2, res_e) = _certify(plain, tmp_path), _certify(desc, tmp_path)
    assert res_e["verdict"] == res_p["verdict"]
    assert res_e["dc_gain"] == res_p["dc_gain"]   # powers of two: the division is exact


@pytest.mark.parametrize("which", ["singular", "rank_deficient_at_double", "wrong_shape"])
def test_singular_or_misshapen_descriptor_E_is_one_line_naming_E(tmp_path, which):
    A, B, C = modal(3, 1, seed=7)
    n = A.shape[0]
    rng = np.random.default_rng(8)
    if which == "singular":
        E = np.eye(n)
        E[2, 2] = 0.0                        # an algebraic state
    elif which == "rank_deficient_at_double":
        U, _ = np.linalg.qr(rng.standard_normal((n, n)))
        E = U @ np.diag([1.0] * (n - 1) + [1e-18]) @ U.T
    else:
        E = np.eye(n + 1)
    plant = _write_mat(tmp_path / which, "p", {"A": A, "B": B, "C": C, "E": E}, sparse=False)
    line = one_line(higs("certify", plant, cwd=tmp_path))
    assert line.startswith(f"higs: {plant}: state_space.file (p.mat): E: expected a"), line


def test_sparse_matrix_with_nonfinite_entries_is_refused_naming_it(tmp_path):
    A, B, C = modal(3, 1, seed=9)
    A[0, 1] = np.inf
    plant = _write_mat(tmp_path / "bad", "p", {"A": A, "B": B, "C": C}, sparse=True)
    line = one_line(higs("certify", plant, cwd=tmp_path))
    assert line.startswith(f"higs: {plant}: state_space.file (p.mat): A: expected a real matrix of finite numbers")


def test_sparse_matrix_too_large_is_refused_before_it_is_densified(tmp_path):
    """A 100000 x 100000 sparse A (a few nonzeros, 80 GB dense) is refused from its shape alone."""
    import scipy.sparse as sp
    from scipy.io import savemat

    n = 100_000
    savemat(tmp_path / "huge.mat", {"A": sp.identity(n, format="csc") * -1.0, "B": sp.csc_matrix(np.ones((n, 1))),
                                    "C": sp.csc_matrix(np.ones((1, n)))})
    (tmp_path / "huge.yaml").write_text("name: huge\nstate_space: {file: huge.mat}\n")
    line = one_line(higs("certify", tmp_path / "huge.yaml", cwd=tmp_path, timeout=120))
    assert "A: expected a square matrix with at most 2000 states, got 100000x100000" in line


# ---------------------------------------------------------------- data files: our words, not the parser's
@pytest.mark.parametrize("row, expected", [
    ("2,abc,-0.2", "frd.file (d.csv): non-numeric data: row 3, column 2 (G11_re): expected a number, got 'abc'"),
    ("2,0.4", "frd.file (d.csv): non-numeric data: row 3 has 2 values but the header names 3"),
])
def test_frd_csv_that_is_not_numbers_names_row_and_column(tmp_path, row, expected):
    (tmp_path / "d.csv").write_text(f"frequency,G11_re,G11_im\n1,0.5,-0.1\n{row}\n3,0.1,-0.3\n")
    (tmp_path / "f.yaml").write_text("name: f\nfrd: {file: d.csv}\n")
    assert one_line(higs("certify", tmp_path / "f.yaml", cwd=tmp_path)) == f"higs: {tmp_path / 'f.yaml'}: {expected}"


@pytest.mark.parametrize("body, expected", [
    (b"0,1,1\n0.1,\xff,1\n", ": not a readable CSV file: expected UTF-8 text, found the byte 0xff"),
    (b"0,1,1\n0.1,1," + b"1" * 200_000 + b"\n", ": row 3: not a readable CSV row (a NUL byte, an unclosed quote "
                                                "or a field longer than 131072 characters)"),
])
def test_input_csv_that_the_csv_module_cannot_read_is_our_one_line(tmp_path, body, expected):
    (tmp_path / "w.csv").write_bytes(b"t,w1,w2\n" + body)
    r = higs("simulate", "mems_2dof", "--controller", "mems_2dof_paper", "--scenario", "file",
             "--input-file", tmp_path / "w.csv", cwd=tmp_path)
    assert one_line(r) == f"higs: {tmp_path / 'w.csv'}{expected}"


def test_frd_mat_with_a_sparse_frequency_vector_reads_as_dense(tmp_path):
    """MATLAB saves a sparse vector as sparse: the data are the same numbers, so the verdict and the
    reported minimum of j(G - G*) agree with the dense file."""
    import scipy.sparse as sp
    from scipy.io import savemat

    w = np.logspace(0, 4, 200)
    G = (1.0 / (100.0**2 - w**2 + 2j * 0.02 * 100.0 * w)).reshape(-1, 1, 1)   # a damped mode: NI
    for kind, freq in (("dense", w[None, :]), ("sparse", sp.csc_matrix(w[None, :]))):
        (tmp_path / kind).mkdir()
        savemat(tmp_path / kind / "d.mat", {"frequency": freq, "response": G})
        (tmp_path / kind / "f.yaml").write_text("name: f\nfrd: {file: d.mat, frequency_unit: rad/s}\n")
    (code_d, res_d), (code_s, res_s) = (_certify(tmp_path / k / "f.yaml", tmp_path) for k in ("dense", "sparse"))
    assert (code_s, res_s["verdict"]) == (code_d, res_d["verdict"]) == (0, "ni")
    assert res_s["frd"]["min_lambda"] == res_d["frd"]["min_lambda"]


# ---------------------------------------------------------------- entries beyond double precision's range
def test_plant_entries_that_overflow_the_analysis_are_refused_naming_the_matrix(tmp_path):
    """4e300 in A made certify end in numpy's "SVD did not converge" traceback."""
    (tmp_path / "p.yaml").write_text("name: big\nstate_space:\n  A: [[0, 1], [-4e300, -4e299]]\n"
                                     "  B: [[0], [1]]\n  C: [[1, 0]]\n")
    line = one_line(higs("certify", tmp_path / "p.yaml", cwd=tmp_path))
    assert line == (f"higs: {tmp_path / 'p.yaml'}: state_space.A: expected entries of magnitude at most 1e+150 "
                    "(larger ones overflow double precision in the analysis; rescale the units), got 4e+300")


@pytest.mark.parametrize("E, expected", [
    (np.eye(8) * 1e-300, "E: expected an E whose inverse keeps A and B in double precision range"),
    (np.diag([1e308] + [1.0] * 7), "E: expected entries of magnitude at most 1e+150"),
])
def test_descriptor_E_that_throws_A_out_of_range_is_refused_naming_E(tmp_path, E, expected):
    A, B, C = modal(4, 1, seed=10)
    plant = _write_mat(tmp_path, "p", {"A": A, "B": B, "C": C, "E": E}, sparse=False)
    assert one_line(higs("certify", plant, cwd=tmp_path)).startswith(f"higs: {plant}: state_space.file (p.mat): {expected}")


@pytest.mark.parametrize("value, cls", [({"x": 1.0}, "struct"), ("text", "char"), (np.array([[np.eye(2)]], dtype=object), "cell")])
def test_mat_variable_that_is_not_a_numeric_matrix_is_named_with_its_class(tmp_path, value, cls):
    A, B, C = modal(1, 1, seed=11)
    plant = _write_mat(tmp_path, "p", {"A": value, "B": B, "C": C}, sparse=False)
    assert one_line(higs("certify", plant, cwd=tmp_path)) == \
        f"higs: {plant}: state_space.file (p.mat): A: expected a numeric matrix, got a MATLAB {cls}"


@pytest.mark.parametrize("old, new, field", [
    ("omega_h: [11516, 11560]", "omega_h: [1e300, 11560]", "controller.omega_h"),   # was numpy's overflow warnings
    ("k_h: [0.5617, 0.6003]", "k_h: [1e100, 0.6003]", "controller.k_h"),
])
def test_continuous_engine_refuses_a_loop_too_fast_to_step_through(tmp_path, old, new, field):
    """The engine's step is at most 2 * 16 / ||M||_1, so T ||M||_1 / 32 steps is a lower bound on
    the work; 1e199 or more of them is refused before the run, naming the gain that sets ||M||."""
    ctrl = _controller(tmp_path, old, new)
    r = higs("simulate", "mems_2dof", "--controller", ctrl, "--engine", "continuous", cwd=tmp_path)
    line = one_line(r)
    assert line.startswith(f"higs: {ctrl}: {field}: expected a loop the continuous engine can step through")
    assert "Warning" not in r.stderr


def test_freq_of_a_sampled_cascade_names_the_controller_file(tmp_path):
    ctrl = tmp_path / "casc.yaml"
    ctrl.write_text("controller: {type: cascade_higs, k_h: [1.0, 0.5], omega_h: [100, 100]}\n"
                    "implementation: {sample_rate_hz: 10000}\n")
    line = one_line(higs("freq", "undamped_oscillator", "--controller", ctrl, cwd=tmp_path))
    assert line.startswith(f"higs: {ctrl}: implementation.sample_rate_hz: the sampled describing function")


def test_batch_timeout_counts_each_plants_own_work_not_its_wait_in_the_queue(tmp_path):
    """One worker, three plants of 1.2 s each (the test hook sleeps while loading) and a timeout of
    2.5 s: together they take 3.6 s, each alone less than its timeout, so all pass; a fourth plant
    of 6 s is timed out in its load stage."""
    import os

    lib = tmp_path / "lib"
    lib.mkdir()
    names = ("chain2_collocated", "undamped_oscillator", "sign_flipped", "beam_pinned_5modes")
    for name in names:
        (lib / f"{name}.yaml").write_bytes((plants_dir() / f"{name}.yaml").read_bytes())
    hook = {"sleep": {**{n: 1.2 for n in names[:3]}, names[3]: 6.0}}
    r = subprocess.run([sys.executable, "-m", "higs_cli", "batch", str(lib), "--jobs", "1", "--timeout-per-plant", "2.5",
                        "-q", "--json", str(tmp_path / "out.json")], capture_output=True, text=True, cwd=tmp_path,
                       timeout=300, env={**os.environ, "HIGS_BATCH_TEST_HOOK": json.dumps(hook)})
    assert r.returncode == 1, r.stderr
    rows = {p["name"] or Path(p["plant_file"]).stem: p for p in json.loads((tmp_path / "out.json").read_text())["plants"]}
    for name in names[:3]:
        assert rows[name]["status"] == "pass" and rows[name]["seconds"] >= 1.2, rows[name]
    assert rows[names[3]]["error"].startswith("timed out after 2.5 s in load (--timeout-per-plant)")


def test_continuous_closed_loop_with_feedthrough_names_the_plant_file(tmp_path):
    (tmp_path / "d.yaml").write_text("name: d\nstate_space: {A: [[0, 1], [-4, -0.4]], B: [[0], [1]], C: [[1, 0]], "
                                     "D: [[0.1]]}\n")
    (tmp_path / "c.yaml").write_text("controller: {type: higs, k_h: 0.5, omega_h: 100}\n")
    line = one_line(higs("simulate", tmp_path / "d.yaml", "--controller", tmp_path / "c.yaml", "--engine", "continuous",
                         cwd=tmp_path))
    assert line.startswith(f"higs: {tmp_path / 'd.yaml'}: state_space.D: the continuous engine needs D = 0")
