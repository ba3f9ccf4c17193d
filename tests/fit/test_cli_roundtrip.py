"""`higs fit` end to end, bad input, and the FRD-only design path (issue 12).

Truth: the bundled frd_beam_measured data are beam_pinned_5modes sampled without noise, so the
beam model's poles and response are the reference; the design reference is the model-based design
of beam_pinned_5modes, run here.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
import frd_cases as F  # noqa: E402

from higs_cli.errors import InputError  # noqa: E402
from higs_cli.io.files import load_plant  # noqa: E402
from higs_cli.plant import FrequencyData  # noqa: E402

NI_VERDICTS = ("ni", "strictly_ni")


def higs(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "higs_cli", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=300)


def one_line_error(p) -> str:
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    lines = [ln for ln in p.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    return lines[0]


def beam_truth():
    return F.true_modes(F.library_model("beam_pinned_5modes").A)


def model_modes(ss) -> list[tuple[float, float]]:
    return F.true_modes(ss.A)


def assert_modes_match(true, found, dw=0.005, dz=0.2):
    from scipy.optimize import linear_sum_assignment

    assert len(found) >= len(true), found
    cost = np.abs(np.log(np.array([f for f, _ in found])[None, :] / np.array([t for t, _ in true])[:, None]))
    for i, j in zip(*linear_sum_assignment(cost)):
        (wt, zt), (wf, zf) = true[i], found[j]
        assert abs(wf - wt) / wt <= dw and abs(zf - zt) / zt <= dz, (true[i], found[j])


# ------------------------------------------------------------------ 5. the command
def test_fit_cli_writes_model_json_report_and_certify_reads_them(tmp_path):
    model, js, rep = tmp_path / "beam_fit.yaml", tmp_path / "fit.json", tmp_path / "rep"
    p = higs("fit", "frd_beam_measured", "-o", model, "--json", js, "--report", rep)
    assert p.returncode == 0, p.stderr
    d = json.loads(js.read_text())
    assert {"model_file", "method", "order", "poles", "misfit", "data_not_ni_bands", "certify"} <= set(d)
    assert Path(d["model_file"]).resolve() == model.resolve() and d["method"] == "modal"
    assert isinstance(d["order"], int) and d["order"] > 0
    assert d["certify"]["verdict"] in NI_VERDICTS
    assert {"median_rel", "max_rel", "per_channel"} <= set(d["misfit"]) and "G11" in d["misfit"]["per_channel"]
    assert isinstance(d["data_not_ni_bands"], list)
    poles = [(q["freq_rad_s"], q["zeta"]) for q in d["poles"] if q["freq_rad_s"] > 0 and q["zeta"] < 1]
    assert_modes_match(beam_truth(), poles)  # the order rule (no --modes) finds the five beam modes
    assert rep.is_dir() and any(rep.iterdir())
    page = "\n".join(f.read_text() for f in rep.iterdir() if f.suffix in (".md", ".html"))
    assert "misfit" in page.lower() and "data:image/png;base64," in page  # per-channel misfit, Bode overlay

    # the written model: full-precision numbers, the data kept, both agree with the truth
    fitted = load_plant(model)
    data = load_plant(F.plants_dir() / "frd_beam_measured.yaml").frd
    assert fitted.ss is not None and fitted.frd is not None
    np.testing.assert_allclose(fitted.frd.omega_rad_s, data.omega_rad_s, rtol=1e-12)
    np.testing.assert_allclose(fitted.frd.response, data.response, rtol=1e-12)
    assert_modes_match(poles, model_modes(fitted.ss), dw=1e-9, dz=1e-7)  # YAML = the fit, to full precision
    w = data.omega_rad_s
    beam = F.response(F.library_model("beam_pinned_5modes"), w)
    Gm = F.response(fitted.ss, w)
    assert np.median(np.abs(Gm - beam) / np.abs(beam)) <= 2 * F.SIGMA

    # `higs certify MODEL.yaml`: the model is NI and its agreement with the data is reported
    cj = tmp_path / "cert.json"
    c = higs("certify", model, "--json", cj)
    assert c.returncode == 0, c.stdout + c.stderr
    cd = json.loads(cj.read_text())
    assert cd["verdict"] in NI_VERDICTS
    agree = cd["frd"]["model_agreement"]
    mine = np.linalg.norm(Gm - data.response, ord=2, axis=(1, 2)) / np.linalg.norm(data.response, ord=2, axis=(1, 2))
    assert agree["median_rel_error"] == pytest.approx(np.median(mine), rel=1e-6, abs=1e-12)
    assert agree["max_rel_error"] == pytest.approx(mine.max(), rel=1e-6, abs=1e-12)


# ------------------------------------------------------------------ bad input: core and command
def _write_frd_plant(folder: Path, stem: str, omega: np.ndarray, G: np.ndarray) -> Path:
    p, m = G.shape[1:]
    cols = ["frequency"] + [f"G{i + 1}{j + 1}_{part}" for i in range(p) for j in range(m) for part in ("re", "im")]
    rows = [[w] + [v for i in range(p) for j in range(m) for v in (G[k, i, j].real, G[k, i, j].imag)]
            for k, w in enumerate(omega)]
    (folder / f"{stem}.csv").write_text(",".join(cols) + "\n" + "\n".join(",".join(repr(float(v)) for v in r)
                                                                          for r in rows) + "\n")
    yml = folder / f"{stem}.yaml"
    yml.write_text(f"name: {stem}\nfrd:\n  file: {stem}.csv\n  frequency_unit: rad/s\n")
    return yml


def _few_points():
    ss = F.library_model("beam_pinned_5modes")
    w = np.geomspace(20.0, 3000.0, 8)  # 8 points, 16 real numbers: less than 5 modes need
    return w, F.response(ss, w)


def _non_square():
    from higs_cli.lti.models import mass_spring_chain

    ss = mass_spring_chain([1.0, 0.5], [1000.0, 500.0], [0.5, 0.2], force_at=[0], measure_at=[0, 1])
    w = np.geomspace(2.0, 500.0, 200)
    return w, F.response(ss, w)


def test_core_bad_input_raises_input_error():
    from higs_cli.fit import fit_frd

    w, G = _few_points()
    with pytest.raises(InputError):
        fit_frd(FrequencyData(w, G, "few"), modes=5)
    data = load_plant(F.plants_dir() / "frd_beam_measured.yaml").frd
    with pytest.raises(InputError, match="band"):
        fit_frd(data, modes=2, band=(1e6, 1e7))
    w, G = _non_square()
    with pytest.raises(InputError, match="square"):
        fit_frd(FrequencyData(w, G, "non-square"), modes=2, method="modal")


def test_cli_bad_input_one_line_exit_2(tmp_path):
    few = _write_frd_plant(tmp_path, "few", *_few_points())
    line = one_line_error(higs("fit", few, "--modes", "5"))
    assert "few" in line and "point" in line.lower(), line
    line = one_line_error(higs("fit", "frd_beam_measured", "--band", "1e6:1e7"))
    assert "band" in line.lower(), line
    nonsq = _write_frd_plant(tmp_path, "nonsq", *_non_square())
    line = one_line_error(higs("fit", nonsq, "--modes", "2"))
    assert "nonsq" in line and "square" in line.lower(), line


# ------------------------------------------------------------------ 6. FRD-only design
CLAIM = re.compile(r"\b(guaranteed|stable|stabilizes|stabilises)\b", re.IGNORECASE)
NEGATION = re.compile(r"\b(no|not|nor|cannot|without|never)\b", re.IGNORECASE)


def stability_claims(text: str) -> list[str]:
    """Sentences that say "guaranteed" / "stable" without a negation before it in the same clause."""
    out = []
    for clause in re.split(r"[.;:()\n]", text):
        for mt in CLAIM.finditer(clause):
            if not NEGATION.search(clause[:mt.start()]):
                out.append(clause.strip())
    return out


def _guarantee_texts(obj, key="") -> list[str]:
    """Every string under a key that names the guarantee, anywhere in a design JSON/YAML tree."""
    if isinstance(obj, dict):
        return [t for k, v in obj.items() for t in _guarantee_texts(v, str(k))]
    if isinstance(obj, list):
        return [t for v in obj for t in _guarantee_texts(v, key)]
    return [obj] if isinstance(obj, str) and ("guarantee" in key or key in ("headline", "summary")) else []


def test_frd_only_design_is_honest_and_works_on_the_data(tmp_path):
    ctrl, dj, fj = tmp_path / "c.yaml", tmp_path / "d.json", tmp_path / "f.json"
    p = higs("design", "frd_beam_measured", "-o", ctrl, "--json", dj)
    assert p.returncode == 0, p.stderr
    # the reference: the model-based design of the beam the data came from
    mj = tmp_path / "m.json"
    q = higs("design", "beam_pinned_5modes", "--json", mj)
    assert q.returncode == 0, q.stderr
    wh_frd = yaml.safe_load(ctrl.read_text())["controller"]["omega_h"][0]
    wh_model = json.loads(mj.read_text())["controller"]["omega_h"]
    wh_model = wh_model[0] if isinstance(wh_model, list) else wh_model
    assert 0.5 <= wh_frd / wh_model <= 2.0, (wh_frd, wh_model)

    d = json.loads(dj.read_text())
    texts = _guarantee_texts(d) + _guarantee_texts(yaml.safe_load(ctrl.read_text()))
    assert any("guarantee" in t for t in texts)  # the guarantee statement is there ...
    claims = [c for t in texts for c in stability_claims(t)]
    assert not claims, claims  # ... and claims no stability
    assert "stability guaranteed" not in ctrl.read_text() + dj.read_text()

    # the achieved peak reduction, on the data, by `higs freq`
    # (exit 1 is the eigenloci check's verdict, e.g. an encirclement count the data grid cannot verify;
    # the peaks are computed either way)
    r = higs("freq", "frd_beam_measured", "--controller", ctrl, "--json", fj)
    assert r.returncode in (0, 1) and "Traceback" not in r.stderr, r.stderr
    f = json.loads(fj.read_text())
    frd_rows = [row for resp in f["responses"] if resp["source"] == "frd" for row in resp["peaks"]]
    assert frd_rows and min(row["reduction_db"] for row in frd_rows) >= 12.0, frd_rows
