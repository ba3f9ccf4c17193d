"""Models from elsewhere: python-control, scipy.signal, MAT files and transfer-function YAML.

Reference plants are written twice by hand, as exact transfer-function coefficients and as an exact
modal state space of the same G(s). Their verdicts follow from physics (a sum of collocated modes
with positive residues is strictly NI, a velocity output is not); every entry point must agree with
the modal YAML, and the frequency responses must agree with each other to round-off.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io
from scipy import signal
from typer.testing import CliRunner

import higs_cli
from higs_cli.errors import ArgumentError, InputError
from higs_cli.lti import freqresp

# G(s) = 1/(s^2 + 0.2 s + 1) + 0.5/(s^2 + 0.1 s + 9), exact in decimal
NUM = [1.5, 0.2, 9.5]
DEN = [1.0, 0.3, 10.02, 1.9, 9.0]
MODAL = """\
name: {name}
state_space:
  A: [[0, 1, 0, 0], [-1, -0.2, 0, 0], [0, 0, 0, 1], [0, 0, -9, -0.1]]
  B: [[0], [1], [0], [1]]
  C: [[{c}]]
"""
POSITION, VELOCITY = "1, 0, 0.5, 0", "0, 1, 0, 0.5"
# 2x2: G = Phi diag(m1, m2) Phi^T, Phi = [[1, 1], [1, -1]]: entries m1 + m2 and m1 - m2
MIMO_NUM = [[[2.0, 0.3, 10.0], [-0.1, 8.0]], [[-0.1, 8.0], [2.0, 0.3, 10.0]]]
MIMO_YAML = """\
name: mimo
state_space:
  A: [[0, 1, 0, 0], [-1, -0.2, 0, 0], [0, 0, 0, 1], [0, 0, -9, -0.1]]
  B: [[0, 0], [1, 1], [0, 0], [1, -1]]
  C: [[1, 0, 1, 0], [1, 0, -1, 0]]
"""
W = np.geomspace(0.05, 50.0, 300)


def _write(tmp_path, name, text):
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


@pytest.fixture()
def modal(tmp_path):
    return higs_cli.load_plant(_write(tmp_path, "pos", MODAL.format(name="pos", c=POSITION)))


def _same_response(a, b, rtol=1e-11):
    Ga, Gb = freqresp(a, W), freqresp(b, W)
    assert np.max(np.abs(Ga - Gb)) <= rtol * np.max(np.abs(Ga))


def test_modal_reference_is_what_physics_says(modal, tmp_path):
    vel = higs_cli.load_plant(_write(tmp_path, "vel", MODAL.format(name="vel", c=VELOCITY)))
    assert higs_cli.certify(modal).verdict == "strictly_ni"
    assert higs_cli.certify(vel).verdict == "not_ni"
    # the hand-written coefficients are the modal model's transfer function
    s = 1j * W
    tf = np.polyval(NUM, s) / np.polyval(DEN, s)
    assert np.max(np.abs(freqresp(modal.ss, W)[:, 0, 0] - tf)) < 1e-12 * np.max(np.abs(tf))


def test_control_ss_and_tf_certify_like_the_yaml(modal, tmp_path):
    control = pytest.importorskip("control")
    want = higs_cli.certify(modal).verdict
    tf = control.tf(NUM, DEN)
    from_tf = higs_cli.Plant.from_control(tf, name="tf")
    _same_response(from_tf.ss, modal.ss)
    assert from_tf.ss.n_states == 4
    assert higs_cli.certify(from_tf).verdict == want
    assert higs_cli.certify(tf).verdict == want                         # the API takes the object itself
    ss = control.ss(modal.ss.A, modal.ss.B, modal.ss.C, modal.ss.D)
    assert higs_cli.Plant.from_control(ss).ss == modal.ss
    assert higs_cli.certify(ss).verdict == want
    vel = higs_cli.load_plant(_write(tmp_path, "vel", MODAL.format(name="vel", c=VELOCITY)))
    tf_vel = control.tf([*NUM, 0.0], DEN)   # velocity output: s times the position transfer function
    _same_response(higs_cli.Plant.from_control(tf_vel).ss, vel.ss)
    assert higs_cli.certify(tf_vel).verdict == higs_cli.certify(vel).verdict == "not_ni"


def test_control_mimo_tf_is_realized_minimally(tmp_path):
    control = pytest.importorskip("control")
    ref = higs_cli.load_plant(_write(tmp_path, "mimo", MIMO_YAML))
    tf = control.tf(MIMO_NUM, [[DEN, DEN], [DEN, DEN]])   # python-control cannot realize this without slycot
    p = higs_cli.Plant.from_control(tf)
    assert p.ss.n_states == ref.ss.n_states == 4          # shared poles appear once (McMillan degree 4)
    _same_response(p.ss, ref.ss)
    assert higs_cli.certify(p).verdict == higs_cli.certify(ref).verdict == "strictly_ni"


def test_control_frd_becomes_measured_data(modal):
    control = pytest.importorskip("control")
    frd = control.frd(control.tf(NUM, DEN), W)
    p = higs_cli.Plant.from_control(frd, name="measured")
    assert p.ss is None and p.frd.response.shape == (W.size, 1, 1)
    assert np.max(np.abs(p.frd.response - freqresp(modal.ss, W))) < 1e-12 * np.max(np.abs(p.frd.response))
    assert higs_cli.certify(p).verdict == "ni"           # over the measured band only
    with pytest.raises(ArgumentError, match="argument sys: expected a continuous-time"):
        higs_cli.Plant.from_control(control.tf(NUM, DEN, 1e-3))


def test_scipy_lti_forms(modal):
    want = higs_cli.certify(modal).verdict
    for lti in (signal.lti(NUM, DEN), signal.TransferFunction(NUM, DEN),
                signal.StateSpace(modal.ss.A, modal.ss.B, modal.ss.C, modal.ss.D),
                signal.TransferFunction(NUM, DEN).to_zpk()):
        p = higs_cli.Plant.from_scipy(lti)
        _same_response(p.ss, modal.ss, rtol=1e-10)
        assert higs_cli.certify(p).verdict == want
    with pytest.raises(ArgumentError, match="argument lti: expected a continuous-time"):
        higs_cli.Plant.from_scipy(signal.dlti(NUM, DEN, dt=1e-3))


def test_mat_state_space_file(tmp_path, modal):
    # what MATLAB's `save model.mat A B C D` writes (a v5 MAT file of double matrices)
    ss = modal.ss
    scipy.io.savemat(tmp_path / "model.mat", {"A": ss.A, "B": ss.B, "C": ss.C, "D": ss.D})
    p = higs_cli.load_plant(_write(tmp_path, "m", "name: m\nstate_space: {file: model.mat}\n"))
    assert p.ss == ss
    assert higs_cli.certify(p).verdict == higs_cli.certify(modal).verdict
    scipy.io.savemat(tmp_path / "nod.mat", {"A": ss.A, "B": ss.B, "C": ss.C})
    assert higs_cli.load_plant(_write(tmp_path, "n", "name: n\nstate_space: {file: nod.mat}\n")).ss == ss


@pytest.mark.parametrize("arrays, field", [
    ({"A": np.eye(4), "B": np.ones((3, 1)), "C": np.ones((1, 4))}, "state_space.file (bad.mat): B"),
    ({"A": np.eye(4), "B": np.ones((4, 1))}, "state_space.file (bad.mat): C"),
    ({"A": np.ones((4, 3)), "B": np.ones((4, 1)), "C": np.ones((1, 4))}, "state_space.file (bad.mat): A"),
    ({"A": np.eye(4), "B": np.ones((4, 1)), "C": np.ones((1, 4)), "D": np.ones((2, 2))},
     "state_space.file (bad.mat): D"),
])
def test_mat_errors_name_file_and_field(tmp_path, arrays, field):
    scipy.io.savemat(tmp_path / "bad.mat", arrays)
    src = _write(tmp_path, "bad", "name: b\nstate_space: {file: bad.mat}\n")
    with pytest.raises(InputError) as exc:
        higs_cli.load_plant(src)
    msg = str(exc.value)
    assert msg.startswith(f"{src}: {field}:") and "\n" not in msg


def test_mat_not_a_mat_file(tmp_path):
    (tmp_path / "junk.mat").write_bytes(b"not a mat file at all" * 10)
    with pytest.raises(InputError, match="state_space.file: not a readable .mat file"):
        higs_cli.load_plant(_write(tmp_path, "j", "name: j\nstate_space: {file: junk.mat}\n"))


def test_transfer_function_yaml_forms(tmp_path, modal):
    want = higs_cli.certify(modal).verdict
    tf = higs_cli.load_plant(_write(tmp_path, "tf", f"name: tf\ntransfer_function: {{num: {NUM}, den: {DEN}}}\n"))
    _same_response(tf.ss, modal.ss)
    poles = np.roots(DEN)
    zeros = np.roots(NUM)
    text = ", ".join(f"'{float(p.real)!r}{float(p.imag):+.17g}j'" for p in poles)
    ztext = ", ".join(f"'{float(z.real)!r}{float(z.imag):+.17g}j'" for z in zeros)
    zpk = higs_cli.load_plant(_write(tmp_path, "zpk", f"name: zpk\ntransfer_function:\n  zpk: {{zeros: [{ztext}], "
                                 f"poles: [{text}], gain: 1.5}}\n"))
    _same_response(zpk.ss, modal.ss, rtol=1e-9)
    mimo = higs_cli.load_plant(_write(tmp_path, "tfm", "name: tfm\ntransfer_function:\n"
                                  f"  num: {MIMO_NUM}\n  den: {[[DEN, DEN], [DEN, DEN]]}\n"))
    assert mimo.ss.n_states == 4
    for p in (tf, zpk, mimo):
        assert higs_cli.certify(p).verdict == want


@pytest.mark.parametrize("block, field", [
    ("{num: [1, 2, 3], den: [1, 1]}", "transfer_function.num"),
    ("{num: [1], den: [0, 0]}", "transfer_function.den"),
    ("{num: [1]}", "transfer_function.den"),
    ("{num: [a], den: [1, 1]}", "transfer_function.num"),
    ("{num: [[[1], [1]]], den: [[[1, 1]]]}", "transfer_function.den"),
    ("{zpk: {poles: ['-1+2j'], gain: 1}}", "transfer_function.zpk.poles"),
    ("{zpk: {poles: [-1], gain: x}}", "transfer_function.zpk.gain"),
    ("{nun: [1], den: [1, 1]}", "transfer_function.nun"),
])
def test_transfer_function_errors_are_one_line(tmp_path, block, field):
    src = _write(tmp_path, "bad", f"name: b\ntransfer_function: {block}\n")
    with pytest.raises(InputError) as exc:
        higs_cli.load_plant(src)
    msg = str(exc.value)
    assert msg.startswith(f"{src}: {field}") and "\n" not in msg, msg
    from higs_cli.cli.app import app

    res = CliRunner().invoke(app, ["certify", str(src)])
    assert res.exit_code == 2 and res.output.strip().count("\n") == 0 and "Traceback" not in res.output


def test_state_space_and_transfer_function_exclude_each_other(tmp_path):
    text = MODAL.format(name="x", c=POSITION) + f"transfer_function: {{num: {NUM}, den: {DEN}}}\n"
    with pytest.raises(InputError, match="transfer_function: give state_space or transfer_function, not both"):
        higs_cli.load_plant(_write(tmp_path, "x", text))


def test_scheduler_without_dask_is_one_line(monkeypatch, tmp_path):
    import higs_cli.cli.commands.batch as batch_cmd
    from higs_cli.cli.app import app

    monkeypatch.setattr(batch_cmd, "_have_dask", lambda: False)
    res = CliRunner().invoke(app, ["batch", str(tmp_path), "--scheduler", "tcp://127.0.0.1:1"])
    assert res.exit_code == 2 and "higs[dask]" in res.output and res.output.strip().count("\n") == 0


def test_run_dask_without_dask_names_the_argument(monkeypatch):
    import sys

    from higs_cli.batch.pool import run_dask

    monkeypatch.setitem(sys.modules, "dask.distributed", None)   # import fails as if not installed
    with pytest.raises(ArgumentError, match=r"argument scheduler: needs Dask.*higs\[dask\]"):
        run_dask([], "tcp://127.0.0.1:1", None, lambda r: None)
