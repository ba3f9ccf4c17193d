"""The plant library: reproducible from its generator, documented, and expectations that agree
with physics (an independent dense frequency sweep) and with `higs certify` (the CI run)."""

from __future__ import annotations

import importlib.util
import io
import subprocess
import sys

import numpy as np
import pytest
import yaml
from batch_helpers import PLANTS, ROOT, check_junit  # noqa: E402  (on sys.path via conftest)

from higs_cli.io.files import load_plant
from higs_cli.lti import freqresp

GENERATED = sorted(p for p in PLANTS.glob("*.yaml") if p.name != "mems_2dof.yaml")


def _generator():
    spec = importlib.util.spec_from_file_location("make_library", ROOT / "tools" / "make_library.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_library_is_reproducible_and_documented():
    gen = _generator()
    lib = gen.library()
    assert len(lib) >= 12
    assert sorted(lib) == [p.name for p in GENERATED]                    # nothing stale, nothing missing
    for name, text in lib.items():
        # numerically, not textually: libm/BLAS may differ in the last bit between machines
        committed = yaml.safe_load((PLANTS / name).read_text())
        _assert_same(committed, yaml.safe_load(text), name)
        assert committed["description"] and committed["source"] and committed["expect"]["verdict"]
        assert "precision" not in committed                              # exact models
    got = np.loadtxt(PLANTS / "data" / "frd_beam_measured.csv", delimiter=",", skiprows=1)
    want = np.loadtxt(io.StringIO(gen.frd_csv()), delimiter=",", skiprows=1)
    assert got.shape == want.shape == (400, 3)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * np.abs(want).max())
    # numbers survive the YAML round trip bit for bit (repr printing, read as floats)
    for x in (1e-05, -3.4562023365333646e-07, 2.5e+20, 0.1, 1500.0):
        assert float(yaml.safe_load(gen.num(x))) == x


def _assert_same(a, b, where: str) -> None:
    """Equal structure and text; numbers equal to 1e-12 relative."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and sorted(a) == sorted(b), where
        for k in a:
            _assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, float):
        assert isinstance(b, float) and b == pytest.approx(a, rel=1e-12, abs=1e-300), \
            f"{where}: rerun python tools/make_library.py"
    else:
        assert a == b, f"{where}: rerun python tools/make_library.py"


def _lambda_min_sweep(plant):
    """Smallest eigenvalue of j(G - G^*) relative to ||G||, on a dense log grid (or the FRD)."""
    if plant.ss is None:
        w, G = plant.frd.omega_rad_s, plant.frd.response
    else:
        ev = np.abs(np.linalg.eigvals(plant.ss.A))
        ev = ev[ev > 1e-9]
        w = np.logspace(np.log10(ev.min() / 100), np.log10(ev.max() * 100), 40000)
        G = freqresp(plant.ss, w)
    H = 1j * (G - np.conj(np.swapaxes(G, 1, 2)))
    lam = np.linalg.eigvalsh(H)[:, 0]
    scale = np.linalg.norm(G, ord=2, axis=(1, 2))
    rel = lam / scale
    return rel.min(), w[rel.argmin()]


@pytest.mark.parametrize("path", GENERATED, ids=lambda p: p.stem)
def test_expectation_agrees_with_physics(path):
    """not_ni plants show a clear violation on the grid; NI plants none; strictly_ni are Hurwitz."""
    plant = load_plant(path)
    verdict = plant.expect["verdict"]
    worst, at = _lambda_min_sweep(plant)
    if verdict == "not_ni":
        assert worst < -1e-3, (worst, at)
    else:
        assert worst > -1e-9, (worst, at)
    if plant.ss is not None:
        re = np.linalg.eigvals(plant.ss.A).real
        scale = np.abs(np.linalg.eigvals(plant.ss.A)).max()
        if verdict == "strictly_ni":
            assert re.max() < 0
        if path.stem in ("undamped_oscillator", "free_mass_flexible"):   # poles on the axis
            assert abs(re.max()) < 1e-12 * scale and verdict == "ni"


def test_ci_run_on_library_passes_and_junit_validates(tmp_path):
    """The CI command: `higs batch plants/ --jobs 2 --junit report.xml` exits 0."""
    junit, out = tmp_path / "report.xml", tmp_path / "out.json"
    r = subprocess.run([sys.executable, "-m", "higs_cli", "batch", str(PLANTS), "--jobs", "2",
                        "--junit", str(junit), "--json", str(out)], capture_output=True, text=True,
                       cwd=tmp_path, timeout=240)
    import json

    plants = json.loads(out.read_text())["plants"]
    bad = [(p["name"], p["verdict"], p["expected_verdict"], p["error"]) for p in plants if p["status"] != "pass"]
    assert r.returncode == 0 and not bad, (bad, r.stderr[-2000:])
    assert len(plants) == len(GENERATED) + 1
    check_junit(junit, len(plants))
    assert ROOT.exists()
