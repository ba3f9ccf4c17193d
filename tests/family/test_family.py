"""Plant families (docs/families.md): the loader, the family loop certificate and NI of every member.

Each numerical claim is compared with something independent: members certified one by one with the
loop certificate, He Z evaluated from each member's state-space matrices on a dense grid, simulation
with both engines, the Routh-Hurwitz closed form of a gain-mode instability, sympy for the NI identity.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from higs_cli.controller import Controller
from higs_cli.errors import InputError
from higs_cli.family import certify_family_loop, certify_family_ni, draw_members, make_family, member_plant
from higs_cli.io.family_files import load_family
from higs_cli.io.files import load_controller
from higs_cli.verdicts import FamilyVerdict, LoopVerdict

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).resolve().parent / "data"
MEMS_FAMILY = DATA / "mems_2dof_family.yaml"


def he_z_min(plant, k_h, tau, nu, w):
    """lambda_min He Z(jw) from the member's own matrices: T - T K G + j w N G (independent of the bound)."""
    ss = plant.ss
    n = ss.A.shape[0]
    out = []
    for wi in w:
        G = ss.C @ np.linalg.solve(1j * wi * np.eye(n) - ss.A, ss.B)
        Z = np.diag(tau) - np.diag(tau * k_h) @ G + 1j * wi * np.diag(nu) @ G
        out.append(np.linalg.eigvalsh(0.5 * (Z + Z.conj().T))[0])
    return np.array(out)


# ---------------------------------------------------------------- loader
def _write(tmp_path, text, name="p.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BASE = """name: fam
state_space:
  A: [[0, 1, 0, 0], [-10000, -2, 0, 0], [0, 0, 0, 1], [0, 0, -40000, -4]]
  B: [[0], [1], [0], [1]]
  C: [[1, 0, 1, 0]]
"""


@pytest.mark.parametrize("block, field", [
    ("", "family"),
    ("family:\n  modes:\n    all: {frequency: [1.1, 0.9]}\n", "family.modes.all.frequency"),
    ("family:\n  modes:\n    all: {frequncy: [0.9, 1.1]}\n", "family.modes.all.frequncy"),
    ("family:\n  modes:\n    per_mode: [{mode: 3, gain: [0.9, 1.1]}]\n", "family.modes.per_mode[0].mode"),
    ("family:\n  modes:\n    all: {damping: [0.5, 200]}\n", "family.modes"),
    ("family:\n  members: [nope.yaml]\n", "family.members[0]"),
])
def test_bad_family_blocks_name_file_and_field(tmp_path, block, field):
    p = _write(tmp_path, BASE + block)
    with pytest.raises(InputError) as err:
        make_family(load_family(p))
    assert str(err.value).startswith(f"{p}: {field}:")


def test_cli_bad_family_is_one_line_exit_2(tmp_path):
    p = _write(tmp_path, BASE + "family:\n  modes:\n    all: {gain: [0, 1]}\n")
    r = subprocess.run([sys.executable, "-m", "higs_cli", "certify", str(p), "--family"], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "family.modes.all.gain[0]" in r.stderr


def test_members_scale_modal_parameters_exactly(tmp_path):
    """A member's poles are exactly the scaled ones, and its residues are the nominal's times the gain."""
    fam = make_family(load_family(_write(tmp_path, BASE + "family:\n  modes:\n    all: {frequency: [0.9, 1.1]}\n")))
    assert [md.number for md in fam.modes] == [1, 2]
    assert np.allclose([md.omega_n for md in fam.modes], [100.0, 200.0])
    assert np.allclose([md.zeta for md in fam.modes], [0.01, 0.01])
    p = np.array([[1.1, 1.5, 0.8], [0.9, 0.5, 1.2]])
    ss = member_plant(fam, p).ss
    lam = np.sort_complex(np.linalg.eigvals(ss.A))
    want = []
    for (a, b, _g), wn, z in ((p[0], 100.0, 0.01), (p[1], 200.0, 0.01)):
        w, zz = a * wn, b * z
        want += [complex(-zz * w, s * w * np.sqrt(1 - zz * zz)) for s in (1, -1)]
    assert np.allclose(lam, np.sort_complex(np.array(want)), rtol=1e-12)
    # collocated position mode: G_k = g omega_d' RJ / d: DC gain g RJ omega_d' / omega_n'^2
    G0 = float(-(ss.C @ np.linalg.solve(ss.A, ss.B))[0, 0])
    want0 = sum(g * np.sqrt(1 - (b * 0.01) ** 2) / (a * wn) / (wn * np.sqrt(1 - 1e-4)) * 1.0
                for (a, b, g), wn in zip(p, (100.0, 200.0)))
    assert G0 == pytest.approx(want0, rel=1e-9)


# ---------------------------------------------------------------- the MEMS family
@pytest.fixture(scope="module")
def mems_family():
    fam = make_family(load_family(MEMS_FAMILY))
    ctrl = load_controller(ROOT / "configs" / "mems_2dof_paper.yaml")
    return fam, ctrl, certify_family_loop(fam, ctrl)


def test_mems_family_verdict_margin_and_scale(mems_family):
    fam, ctrl, res = mems_family
    assert res.family_verdict == FamilyVerdict.CERTIFIED
    assert res.margin_lower_bound > 0
    assert res.largest_interval_scale is not None and res.largest_interval_scale >= 1.0
    assert all(ok for s, ok in res.scales_checked if s <= res.largest_interval_scale)
    # the worst member's reported margin is He Z of that member, recomputed from its own matrices
    w = res.worst_member
    tau, nu = np.array(res.multipliers["tau"]), np.array(res.multipliers["nu_s"])
    k = np.asarray(ctrl.k_h, float)
    val = he_z_min(member_plant(fam, np.array(w.params)), k, tau, nu, [w.at_rad_s])[0]
    assert val == pytest.approx(w.margin, rel=1e-6, abs=1e-9)
    assert w.margin > 0


def test_mems_200_members_certified_alone_and_simulated(mems_family):
    """200 drawn members: each certified alone; He Z > 0 with the family's multipliers on a dense grid;
    each simulated with both engines settles."""
    from higs_cli.api import simulate
    from higs_cli.loop.core import certify_loop

    fam, ctrl, res = mems_family
    assert res.family_verdict == FamilyVerdict.CERTIFIED
    tau, nu = np.array(res.multipliers["tau"]), np.array(res.multipliers["nu_s"])
    k = np.asarray(ctrl.k_h, float)
    draws = draw_members(fam, 200, seed=2025)
    w = np.concatenate([[0.0], np.geomspace(1e2, 1e6, 400), np.linspace(2.0e4, 2.6e4, 300)])
    for i, p in enumerate(draws):
        member = member_plant(fam, p, name=f"member_{i}")
        assert np.min(he_z_min(member, k, tau, nu, w)) > 0
        cert = certify_loop(member, ctrl, engine="continuous", gain_range=False)
        assert cert.verdict == LoopVerdict.CERTIFIED, (i, p.tolist(), cert.reason)
    for i, p in enumerate(draws):  # every member, both engines: a 50 ms pulse edge, then 10 ms more
        member = member_plant(fam, p, name=f"member_{i}")
        for engine in ("continuous", "discrete"):
            run = simulate(member, ctrl, "pulse", engine=engine, sample_rate_hz=80000.0, duration=0.06)
            assert all(m.settled and m.edges >= 1 for m in run.metrics["closed_loop"]), (i, engine)


# ---------------------------------------------------------------- a gain-mode instability inside the family
R1, Q2, ZETA, W1, W2 = 5000.0, 0.05, 0.0005, 100.0, 75.0


def _routh_window(lo, hi):
    """The omega_2 interval where 1 - G(s) (positive feedback, k = 1) has a root with Re s > 0: the
    Routh-Hurwitz determinant c3 c2 c1 - c1^2 - c3^2 c0 of the quartic, a polynomial in omega_2."""
    from numpy.polynomial import Polynomial as P

    w = P([0.0, 1.0])
    a1, a2 = 2 * ZETA * W1, 2 * ZETA * w
    c3 = a1 + a2
    c2 = W1 ** 2 + w ** 2 + a1 * a2 - R1 + Q2
    c1 = a1 * w ** 2 + a2 * W1 ** 2 - R1 * a2 + Q2 * a1
    c0 = W1 ** 2 * w ** 2 - R1 * w ** 2 + Q2 * W1 ** 2
    delta = c3 * c2 * c1 - c1 ** 2 - c3 ** 2 * c0
    r = [x.real for x in delta.roots() if abs(x.imag) < 1e-9 and lo < x.real < hi]
    assert len(r) == 2
    return min(r), max(r)


def test_interior_gain_mode_instability_is_found(tmp_path):
    text = f"""name: spill
state_space:
  A: [[0, 1, 0, 0], [{-W1 ** 2}, {-2 * ZETA * W1}, 0, 0], [0, 0, 0, 1], [0, 0, {-W2 ** 2}, {-2 * ZETA * W2}]]
  B: [[0], [1], [0], [1]]
  C: [[{R1}, 0, {-Q2}, 0]]
family:
  modes:
    per_mode: [{{mode: 1, frequency: [0.9, 1.0]}}]
"""
    path = _write(tmp_path, text)
    fam = make_family(load_family(path))
    lo, hi = _routh_window(0.9 * W2, W2)
    assert (hi - lo) / lo < 0.01 and 0.9 * W2 < lo and hi < W2  # an interior window, narrower than 1 %
    ctrl = Controller("higs", k_h=(1.0,), omega_h=(10.0,))
    res = certify_family_loop(fam, ctrl, interval_scale=False)
    assert res.family_verdict == FamilyVerdict.NOT_CERTIFIED
    w2 = res.worst_member.params[0][0] * W2
    assert abs(w2 - 0.5 * (lo + hi)) <= 0.01 * 0.5 * (lo + hi)
    assert lo <= w2 <= hi
    ss = member_plant(fam, np.array(res.worst_member.params)).ss
    assert np.max(np.linalg.eigvals(ss.A + ss.B @ ss.C).real) > 0
    # the corners are stable: a grid of the end points alone would have missed it
    for a in (0.9, 1.0):
        ssa = member_plant(fam, np.array([[a, 1, 1], [1, 1, 1]])).ss
        assert np.max(np.linalg.eigvals(ssa.A + ssa.B @ ssa.C).real) < 0
    # the command: exit 1, JSON under family with the same worst member
    import json

    ctrl_file = _write(tmp_path, "name: c\ncontroller: {type: higs, k_h: 1.0, omega_h: 10}\n", "c.yaml")
    r = subprocess.run([sys.executable, "-m", "higs_cli", "certify", str(path), "--family", "--controller", str(ctrl_file),
                        "--json", str(tmp_path / "out.json")], capture_output=True, text=True)
    assert r.returncode == 1, r.stderr
    out = json.loads((tmp_path / "out.json").read_text())["family"]
    assert out["family_verdict"] == FamilyVerdict.NOT_CERTIFIED
    assert out["worst_member"]["params"][0][0] == pytest.approx(res.worst_member.params[0][0], rel=1e-12)


# ---------------------------------------------------------------- members: three FRD files
def test_frd_members_certified_on_measured_band_only(tmp_path):
    f = np.geomspace(1.0, 400.0, 300)
    names = []
    for i, s in enumerate((0.97, 1.0, 1.03)):
        s_ = 2j * np.pi * f
        G = 1.0 / (s_ ** 2 + 2 * 0.02 * (2 * np.pi * 30 * s) * s_ + (2 * np.pi * 30 * s) ** 2) * 3e4
        csv = tmp_path / f"dev{i}.csv"
        csv.write_text("frequency,G11_re,G11_im\n" + "".join(f"{float(a)!r},{float(g.real)!r},{float(g.imag)!r}\n" for a, g in zip(f, G)))
        _write(tmp_path, f"name: dev{i}\nfrd:\n  file: dev{i}.csv\n  frequency_unit: Hz\n", f"dev{i}.yaml")
        names.append(f"dev{i}.yaml")
    nominal = _write(tmp_path, "name: devices\nfrd:\n  file: dev1.csv\n  frequency_unit: Hz\nfamily:\n  members: ["
                     + ", ".join(names) + "]\n")
    fam = make_family(load_family(nominal))
    ctrl = Controller("higs", k_h=(0.5 / (3e4 / (2 * np.pi * 30 * 0.97) ** 2),), omega_h=(50.0,))
    res = certify_family_loop(fam, ctrl)
    assert res.family_verdict == FamilyVerdict.CERTIFIED_ON_MEASURED_BAND
    assert [m.verdict for m in res.members] == [LoopVerdict.CERTIFIED_ON_MEASURED_BAND] * 3
    assert "measured band" in res.reason and "measured band" in " ".join(res.notes)
    r = subprocess.run([sys.executable, "-m", "higs_cli", "certify", str(nominal), "--family", "--controller",
                        str(_write(tmp_path, f"name: c\ncontroller: {{type: higs, k_h: {ctrl.k_h[0]!r}, omega_h: 50}}\n",
                                   "c.yaml"))], capture_output=True, text=True)
    assert r.returncode == 1 and "certified_on_measured_band" in r.stdout and "measured band" in r.stdout


# ---------------------------------------------------------------- NI of every member
def test_ni_theorem_of_collocated_modal_families(tmp_path):
    """Collocated modes with PSD residues: certified for every scaling; checked symbolically (sympy) and
    by a dense mpmath sweep of j(G - G*) on drawn members; a sign-flipped mode is not certified."""
    import mpmath
    import sympy as sp

    w, wn, z, R, S = sp.symbols("w omega_n zeta R S", positive=True)  # S = sqrt(1 - zeta^2)
    wd = wn * S
    G = wd * R / (wn ** 2 - w ** 2 + 2 * sp.I * z * wn * w)
    expr = sp.simplify(-2 * sp.im(sp.expand_complex(G)))
    want = 4 * z * wn * w * wd * R / ((wn ** 2 - w ** 2) ** 2 + 4 * z ** 2 * wn ** 2 * w ** 2)
    assert sp.simplify(expr - want) == 0

    fam = make_family(load_family(_write(tmp_path, BASE + "family:\n  modes:\n    all: {frequency: [0.5, 2.0], "
                                         "damping: [0.1, 10], gain: [0.2, 5]}\n")))
    res = certify_family_ni(fam)
    assert res.family_verdict == FamilyVerdict.CERTIFIED
    mpmath.mp.dps = 30
    for p in draw_members(fam, 5, seed=7):
        ss = member_plant(fam, p).ss
        A, B, C = (mpmath.matrix(x.tolist()) for x in (ss.A, ss.B, ss.C))
        for wi in np.geomspace(1.0, 1e4, 120):
            Gm = (C * mpmath.inverse(1j * wi * mpmath.eye(4) - A) * B)[0, 0]
            assert -2 * mpmath.im(Gm) >= 0
    flipped = BASE.replace("C: [[1, 0, 1, 0]]", "C: [[1, 0, -1, 0]]")
    fam2 = make_family(load_family(_write(tmp_path, flipped + "family:\n  modes:\n    all: {gain: [0.9, 1.1]}\n",
                                          "f.yaml")))
    assert certify_family_ni(fam2).family_verdict == FamilyVerdict.NOT_CERTIFIED
