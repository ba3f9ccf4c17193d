"""Issue 10, group 6: the sampled describing function exists below Nyquist only. Points above it
are never dropped silently: some -> a note naming them; all -> one line, exit 2."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from higs_cli.cli.app import app
from higs_cli.freq.loop import frequency_response
from higs_cli.io.files import load_controller, load_plant

FS = 100.0  # Hz: Nyquist at 50 Hz
WN = 2 * np.pi * 200.0


def _frd_plant(tmp_path, f_lo: float):
    f = np.geomspace(f_lo, 400.0, 50)
    s = 2j * np.pi * f
    G = WN ** 2 / (s * s + 0.04 * WN * s + WN ** 2)
    np.savetxt(tmp_path / "m.csv", np.column_stack([f, G.real, G.imag]), delimiter=",",
               header="frequency,G11_re,G11_im", comments="")
    (tmp_path / "p.yaml").write_text(f"name: frd\nfrd: {{file: m.csv}}\nimplementation: {{sample_rate_hz: {FS}}}\n")
    (tmp_path / "c.yaml").write_text("controller: {type: higs, k_h: 0.5, omega_h: 600}\n")
    return f, str(tmp_path / "p.yaml"), str(tmp_path / "c.yaml")


def test_points_above_nyquist_are_named_not_dropped_silently(tmp_path):
    f, plant, ctrl = _frd_plant(tmp_path, 20.0)
    above = f[f >= FS / 2]  # counted here from the data file, independently of the tool
    res = frequency_response(load_plant(plant), load_controller(ctrl), sampled=True)
    (r,) = res.responses
    np.testing.assert_allclose(r.omega_rad_s / (2 * np.pi), f[f < FS / 2], rtol=1e-14)  # exactly those below
    (text,) = res.omitted
    assert text.startswith(f"frd: {above.size} of {f.size} frequency points") and "Nyquist frequency 50 Hz" in text
    assert res.to_dict()["omitted_above_nyquist"] == [text]
    out = CliRunner().invoke(app, ["freq", plant, "--controller", ctrl, "--engine", "discrete",
                                   "--json", str(tmp_path / "r.json")])
    assert out.exit_code in (0, 1) and f"note: {text}" in out.stdout
    assert json.loads((tmp_path / "r.json").read_text())["omitted_above_nyquist"] == [text]
    cont = frequency_response(load_plant(plant), load_controller(ctrl), sampled=False)
    assert cont.omitted == () and cont.responses[0].omega_rad_s.size == f.size  # continuous DF: every point


def test_every_point_above_nyquist_is_one_line_exit_2(tmp_path):
    f, plant, ctrl = _frd_plant(tmp_path, 100.0)
    assert f.min() >= FS / 2
    out = CliRunner().invoke(app, ["freq", plant, "--controller", ctrl, "--engine", "discrete"])
    assert out.exit_code == 2 and out.stdout == "", out.stdout
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr
    assert "implementation.sample_rate_hz" in lines[0] and f"all {f.size} frequency points" in lines[0]
    assert "Nyquist frequency 50 Hz" in lines[0]
