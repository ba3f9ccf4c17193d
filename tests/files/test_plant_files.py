"""Plant-file loading: every malformed case is one InputError naming file, field and expectation."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from higs_cli.errors import InputError
from higs_cli.io.files import load_plant
from higs_cli.lti import freqresp
from higs_cli.lti.models import modal_plant

GOOD = """\
name: two_mode
state_space:
  A: [[0, 1, 0, 0], [-4, -0.2, 0, 0], [0, 0, 0, 1], [0, 0, -100, -1]]
  B: [[0], [1], [0], [1]]
  C: [[1, 0, 1, 0]]
"""


def write(tmp_path, text, name="plant.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def expect_error(path, field_part, message_part):
    with pytest.raises(InputError) as info:
        load_plant(path)
    err = info.value
    assert err.source == str(path)
    assert field_part in err.field, (err.field, str(err))
    assert message_part.lower() in str(err).lower(), str(err)
    assert "\n" not in str(err)
    return err


def test_good_file_loads_with_zero_D(tmp_path):
    plant = load_plant(write(tmp_path, GOOD))
    assert plant.shape == (1, 1)
    assert plant.ss.n_states == 4
    np.testing.assert_array_equal(plant.ss.D, np.zeros((1, 1)))
    assert plant.precision is None


@pytest.mark.parametrize(
    "text, field, message",
    [
        ("- 1\n- 2\n", "top level", "mapping"),
        ("just text\n", "top level", "mapping"),
        ("", "top level", "mapping"),
        ("name: x\nstate_space: {A: [[1]], B: [[1]], C: [[1]]}\nstate_spce: 1\n", "state_spce", "did you mean 'state_space'"),
        ("name: x\nstate_space: {A: [[1]], B: [[1]], C: [[1]], E: [[1]]}\n", "state_space.E", "unknown key"),
        ("name: x\nstate_space: {A: [[1]], B: [[1]], c: [[1]]}\n", "state_space.c", "did you mean 'C'"),
        ("state_space: {A: [[1]], B: [[1]], C: [[1]]}\n", "name", "missing"),
        ("name: x\n", "state_space", "needs state_space, frd"),
        ("name: x\nfrd:\nstate_space:\n", "state_space", "needs state_space, frd"),  # found by the fuzz test
        ("name: x\nstate_space: {A: [[1]], C: [[1]]}\n", "state_space.B", "missing"),
        ("name: x\nstate_space: [1, 2]\n", "state_space", "mapping"),
        ("name: x\nstate_space: {A: [[1, 2], [3]], B: [[1], [1]], C: [[1, 1]]}\n", "state_space.A[1]", "ragged"),
        ("name: x\nstate_space: {A: [[1, 2], [3, abc]], B: [[1], [1]], C: [[1, 1]]}\n", "state_space.A[1][1]", "expected a number"),
        ("name: x\nstate_space: {A: [[.nan]], B: [[1]], C: [[1]]}\n", "state_space.A[0][0]", "finite"),
        ("name: x\nstate_space: {A: [[-1]], B: [[.inf]], C: [[1]]}\n", "state_space.B[0][0]", "finite"),
        ("name: x\nstate_space: {A: [[-1]], B: [[true]], C: [[1]]}\n", "state_space.B[0][0]", "expected a number"),
        ("name: x\nstate_space: {A: [[1, 2]], B: [[1]], C: [[1, 1]]}\n", "state_space.A", "square"),
        ("name: x\nstate_space: {A: [[-1, 0], [0, -2]], B: [[1]], C: [[1, 1]]}\n", "state_space.B", "2 rows"),
        ("name: x\nstate_space: {A: [[-1, 0], [0, -2]], B: [[1], [1]], C: [[1]]}\n", "state_space.C", "2 columns"),
        ("name: x\nstate_space: {A: [[-1]], B: [[1]], C: [[1]], D: [[0, 0]]}\n", "state_space.D", "1x1"),
        ("name: x\nstate_space: {A: [], B: [[1]], C: [[1]]}\n", "state_space.A", "non-empty"),
        ("name: x\nstate_space: {A: 5, B: [[1]], C: [[1]]}\n", "state_space.A", "matrix"),
        ("name: x\nstate_space: {A: [5], B: [[1]], C: [[1]]}\n", "state_space.A[0]", "row"),
        ("name: ''\nstate_space: {A: [[-1]], B: [[1]], C: [[1]]}\n", "name", "non-empty"),
        ("name: x\nstate_space: {A: [[-1]], B: [[1]], C: [[1]]}\nprecision: fine\n", "precision", "auto"),
        ("name: x\nstate_space: {A: [[-1]], B: [[1]], C: [[1]]}\nprecision: -0.1\n", "precision", ">= 0"),
        ("name: x\nstate_space: {A: [[-1]], B: [[1]], C: [[1]]}\ninputs: [a, b]\n", "inputs", "1 names"),
        ("name: x\nstate_space: {A: [[-1]], B: [[1]], C: [[1]]}\nimplementation: {sample_rate_hz: -5}\n", "implementation.sample_rate_hz", "> 0"),
        ("name: x\nstate_space: {A: [[-1]], B: [[1]], C: [[1]]}\nimplementation: {delay_samples: 1.5}\n", "implementation.delay_samples", "whole number"),
        ("name: x\nstate_space: {A: [[-1]], B: [[1]], C: [[1]]}\nimplementation: {sample_rate: 8}\n", "implementation.sample_rate", "did you mean 'sample_rate_hz'"),
        ("name: x\nstate_space: {A: [[-1]], B: [[1]], C: [[1]]}\nexpect: {verdict: maybe}\n", "expect.verdict", "strictly_ni"),
        ("name: x\nstate_space: {A: [[-1]], B: [[1]], C: [[1]]}\nfrd: {frequency_unit: Hz}\n", "frd.file", "missing"),
        ("name: x\nstate_space: {A: [[-1]], B: [[1]], C: [[1]]}\nfrd: {file: d.csv, frequency_unit: kHz}\n", "frd.frequency_unit", "Hz or rad/s"),
        ("name: x\nfrd: {file: nowhere.csv}\n", "frd.file", "not found"),
        ("name: x\nfrd: {file: data.txt}\n", "frd.file", "not found"),
        ("name: [x\n", "line", "invalid YAML"),
        ("name: x\n  bad: indent\n", "line", "invalid YAML"),
        ("name: !!python/object/apply:os.system ['echo hacked']\n", "line", "invalid YAML"),
    ],
)
def test_malformed_plant_files(tmp_path, text, field, message):
    expect_error(write(tmp_path, text), field, message)


def test_missing_file_and_directory(tmp_path):
    expect_error(tmp_path / "absent.yaml", "", "not found")
    expect_error(tmp_path, "", "directory")


def test_binary_file(tmp_path):
    p = tmp_path / "binary.yaml"
    p.write_bytes(b"\xff\xfe\x00\x01garbage\x80")
    expect_error(p, "", "UTF-8")


def test_absurd_size_is_rejected_before_arrays_are_built(tmp_path):
    rows = ", ".join("[0]" for _ in range(2500))
    p = write(tmp_path, f"name: big\nstate_space: {{A: [{rows}], B: [[1]], C: [[1]]}}\n")
    expect_error(p, "state_space.A", "at most 2000")


def test_deep_nesting(tmp_path):
    p = write(tmp_path, "name: x\ndescription: " + "[" * 60 + "]" * 60 + "\n")
    expect_error(p, "", "nesting too deep")


def test_yaml_alias_bomb_is_bounded(tmp_path):
    # billion-laughs style: aliases expand to a huge tree; the depth/size checks stop it
    lines = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    for i in range(1, 9):
        lines.append(f"a{i}: &a{i} [*a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}]")
    p = write(tmp_path, "\n".join(lines) + "\nname: x\n")
    expect_error(p, "a0", "unknown key")


def test_precision_auto_is_half_a_unit_in_the_last_printed_decimal(tmp_path):
    p = write(tmp_path, """\
        name: printed
        state_space:
          A: [[-6989.99, 1.5e3], [-1058.081, -7]]
          B: [[157.8], [0.25]]
          C: [[1.1516e4, -2]]
        precision: auto
        """)
    plant = load_plant(p)
    np.testing.assert_allclose(plant.precision.dA, [[0.005, 50.0], [0.0005, 0.5]])
    np.testing.assert_allclose(plant.precision.dB, [[0.05], [0.005]])
    np.testing.assert_allclose(plant.precision.dC, [[0.5, 0.5]])
    np.testing.assert_array_equal(plant.precision.dD, [[0.0]])


def test_mems_plant_matches_the_paper(mems_plant):
    # numbers from the paper / docs/theory.md §8
    assert mems_plant.shape == (2, 2)
    assert mems_plant.ss.A[1, 2] == -1058.081
    assert mems_plant.precision.dA[1, 2] == pytest.approx(0.0005)
    assert mems_plant.implementation.sample_rate_hz == 80000
    poles = np.sort_complex(np.linalg.eigvals(mems_plant.ss.A))
    np.testing.assert_allclose(poles.real, [-289.91, -289.91, -267.86, -267.86], atol=0.01)
    np.testing.assert_allclose(np.sort(np.abs(poles.imag)), [22996.44, 22996.44, 23075.27, 23075.27], atol=0.01)


# ----------------------------------------------------------------- FRD files
def _model():
    return modal_plant([10.0, 60.0], [0.05, 0.02], np.array([[1.0, 0.5], [0.3, -0.8]]))


def _frd_yaml(tmp_path, fname, unit="Hz"):
    return write(tmp_path, f"name: measured\nfrd: {{file: {fname}, frequency_unit: {unit}}}\n")


def test_frd_csv_re_im_matches_model(tmp_path):
    ss = _model()
    f_hz = np.geomspace(0.1, 100, 50)
    G = freqresp(ss, 2 * np.pi * f_hz)
    cols = ["frequency"] + [f"G{i}{j}_{k}" for i in (1, 2) for j in (1, 2) for k in ("re", "im")]
    data = [f_hz] + [getattr(G[:, i, j], k) for i in range(2) for j in range(2) for k in ("real", "imag")]
    np.savetxt(tmp_path / "d.csv", np.column_stack(data), delimiter=",", header=",".join(cols), comments="")
    plant = load_plant(_frd_yaml(tmp_path, "d.csv"))
    assert plant.ss is None and plant.shape == (2, 2)
    np.testing.assert_allclose(plant.frd.omega_rad_s, 2 * np.pi * f_hz)
    np.testing.assert_allclose(plant.frd.response, G, rtol=1e-12, atol=1e-15)


def test_frd_csv_mag_db_phase_in_rad_s(tmp_path):
    ss = modal_plant([10.0], [0.05], np.array([[2.0]]))
    w = np.geomspace(1, 100, 30)
    G = freqresp(ss, w)[:, 0, 0]
    arr = np.column_stack([w, 20 * np.log10(np.abs(G)), np.degrees(np.angle(G))])
    np.savetxt(tmp_path / "d.csv", arr, delimiter=",", header="frequency,G11_mag_db,G11_phase_deg", comments="")
    plant = load_plant(_frd_yaml(tmp_path, "d.csv", unit="rad/s"))
    np.testing.assert_allclose(plant.frd.response[:, 0, 0], G, rtol=1e-10)


def test_frd_npz_and_mat(tmp_path):
    from scipy.io import savemat

    ss = _model()
    f = np.geomspace(0.5, 50, 20)
    G = freqresp(ss, 2 * np.pi * f)
    np.savez(tmp_path / "d.npz", frequency=f, response=G)
    savemat(tmp_path / "d.mat", {"frequency": f, "response": G})
    for name in ("d.npz", "d.mat"):
        plant = load_plant(_frd_yaml(tmp_path, name))
        np.testing.assert_allclose(plant.frd.response, G, rtol=1e-12)


@pytest.mark.parametrize(
    "content, message",
    [
        ("freq_x,G11_re,G11_im\n1,1,0\n2,1,0\n", "header starting with 'frequency'"),
        ("frequency,G11_re\n1,1\n2,1\n", "_re/_im"),
        ("frequency,G11_re,G11_im,G22_re,G22_im\n1,1,0,1,0\n2,1,0,1,0\n", "missing columns for G12"),
        ("frequency,H11\n1,1\n", "column 2"),
        ("frequency,G11_re,G11_im\n1,1,0\n1,1,0\n", "strictly increasing"),
        ("frequency,G11_re,G11_im\n-1,1,0\n2,1,0\n", "positive"),
        ("frequency,G11_re,G11_im\n1,nan,0\n2,1,0\n", "NaN"),
        ("frequency,G11_re,G11_im\n1,x,0\n2,1,0\n", "non-numeric"),
        ("frequency,G11_re,G11_im\n1,1\n2,1,0\n", "non-numeric"),
        ("frequency,G11_re,G11_im\n1,1,0\n", "at least 2"),
    ],
)
def test_malformed_frd_csv(tmp_path, content, message):
    (tmp_path / "d.csv").write_text(content)
    expect_error(_frd_yaml(tmp_path, "d.csv"), "frd.file", message)


def test_malformed_frd_npz(tmp_path):
    np.savez(tmp_path / "d.npz", freq=np.arange(1, 4.0), response=np.ones((3, 1, 1)))
    expect_error(_frd_yaml(tmp_path, "d.npz"), "frd.file", "missing array 'frequency'")
    (tmp_path / "e.npz").write_bytes(b"not a zip")
    expect_error(_frd_yaml(tmp_path, "e.npz"), "frd.file", "not a readable .npz")
    np.savez(tmp_path / "f.npz", frequency=np.arange(1, 4.0), response=np.ones((4, 1, 1)))
    expect_error(_frd_yaml(tmp_path, "f.npz"), "frd.file", "shape")


def test_frd_shape_must_match_model(tmp_path):
    f = np.geomspace(1, 10, 5)
    np.savez(tmp_path / "d.npz", frequency=f, response=np.ones((5, 2, 2)))
    p = write(tmp_path, "name: x\nstate_space: {A: [[-1]], B: [[1]], C: [[1]]}\nfrd: {file: d.npz}\n")
    expect_error(p, "frd.file", "model is 1x1")


def test_error_messages_stay_on_one_line_with_control_characters_in_keys(tmp_path):
    p = write(tmp_path, '"a\\nb\\tc": 1\nname: x\n')
    err = expect_error(p, "a\\nb\\tc", "unknown key")
    assert "\n" not in str(err) and "\t" not in str(err)
