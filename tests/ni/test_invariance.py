"""Issue 9: a verdict must not depend on the realization, the units or the machine.

Truth: the library plants' ``expect:`` verdicts (checked against physics by
tests/batch/test_library.py); for generated plants, physics (collocated force/position modes,
rigid bodies with positive mass: NI; velocity outputs: not NI) with the verdict known by
construction. The transforms keep G(s) (similarity, permutation) or change only its units, so:
- units change (outputs x 1e-6, inputs x 1e3, time in ms): the same verdict, every band edge x 1e-3;
- similarity with cond(T) up to 1e6: an NI plant never becomes a confident ``not_ni``, a plant with a
  real violation stays ``not_ni``;
- the same permutation of inputs and outputs: the same verdict and the same bands.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from higs_cli.data import plants_dir
from higs_cli.io.files import load_plant
from higs_cli.lti.models import mass_spring_chain, modal_plant
from higs_cli.ni import certify
from tests.ni.physics_plants import (
    TIME,
    P,
    append_hidden_mode,
    check_named,
    permute,
    real_violation,
    rigid_flexible,
    rotate,
    similarity,
    transformed_plant,
    units_change,
    units_precision,
)

LIB = sorted(p for p in plants_dir().glob("*.yaml") if load_plant(p).ss is not None)
MIMO = [p for p in LIB if load_plant(p).ss.n_inputs > 1]
RTOL_EDGE = 1e-6


_GIVEN: dict = {}


def certify_given(path):
    """certify() of a library plant as given, once per run (the units and permutation tests share it)."""
    if path not in _GIVEN:
        _GIVEN[path] = certify(load_plant(path))
    return _GIVEN[path]


def allowed_after_similarity(expected: str) -> set[str]:
    """Verdicts an NI plant may get after a badly conditioned change of coordinates."""
    if expected == "not_ni":
        return {"not_ni"}
    ok = {expected, "ni_within_precision", "undecided"}
    if expected == "strictly_ni":
        ok.add("ni")  # weaker, still true
    return ok


def exact_verdict(plant) -> str:
    """The verdict of the plant as an exact model (no precision): what the similarity must keep."""
    v = plant.expect["verdict"]
    return "not_ni" if v == "ni_within_precision" else v  # mems_2dof: the printed model violates NI


def _edge(x):
    return None if x is None else float(x)


def assert_bands_scale(r0, r1, factor: float):
    """Every band of r1 is the band of r0 with both edges multiplied by ``factor`` (6+ digits)."""
    b0 = sorted(r0.violation_bands, key=lambda b: (b.source, b.lo_rad_s or 0.0))
    b1 = sorted(r1.violation_bands, key=lambda b: (b.source, b.lo_rad_s or 0.0))
    assert len(b0) == len(b1), ([(b.lo_rad_s, b.hi_rad_s) for b in b0], [(b.lo_rad_s, b.hi_rad_s) for b in b1])
    for a, b in zip(b0, b1):
        for ea, eb in ((_edge(a.lo_rad_s), _edge(b.lo_rad_s)), (_edge(a.hi_rad_s), _edge(b.hi_rad_s))):
            assert (ea is None) == (eb is None), (a, b)
            if ea is not None:
                assert abs(eb - factor * ea) <= RTOL_EDGE * factor * abs(ea), (a, b)
        assert getattr(a, "edge_limited_by_roundoff", False) == getattr(b, "edge_limited_by_roundoff", False)


# ------------------------------------------------------------------ the library
@pytest.mark.parametrize("path", LIB, ids=lambda p: p.stem)
def test_library_units_change_changes_only_units(path):
    plant = load_plant(path)
    r0 = certify_given(path)
    assert r0.verdict == plant.expect["verdict"], r0.summary
    r1 = certify(transformed_plant(plant, units_change(plant.ss), "units", units_precision(plant.precision)))
    assert r1.verdict == r0.verdict, r1.summary
    assert_bands_scale(r0, r1, TIME)


@pytest.mark.parametrize("path", LIB, ids=lambda p: p.stem)
def test_library_cond_1e6_similarity(path):
    """NI plants: never a confident not_ni. Not-NI plants: a violation of the transformed floats that
    exceeds 16x the componentwise round-off bound (50-digit lambda_min) must give not_ni and a band
    containing that frequency; below that level not_ni, undecided or ni_within_precision, never ni."""
    plant = load_plant(path)
    expected = exact_verdict(plant)
    ss = similarity(plant.ss, 1e6, np.random.default_rng(20260916))
    r = certify(transformed_plant(plant, ss, "sim"))
    if expected != "not_ni":
        assert r.verdict in allowed_after_similarity(expected), r.summary
        return
    w = real_violation(ss)
    if w is None:
        assert r.verdict in ("not_ni", "undecided", "ni_within_precision"), r.summary
        return
    assert r.verdict == "not_ni", r.summary
    assert any((b.lo_rad_s or 0.0) <= w <= (b.hi_rad_s or np.inf) for b in r.violation_bands), \
        (w, [(b.lo_rad_s, b.hi_rad_s) for b in r.violation_bands])


@pytest.mark.parametrize("path", MIMO, ids=lambda p: p.stem)
def test_library_channel_permutation(path):
    plant = load_plant(path)
    r0 = certify_given(path)
    m = plant.ss.n_inputs
    perm = np.roll(np.arange(m), 1)  # [1, 0] or a 4-cycle
    pr = plant.precision
    if pr is not None:
        from higs_cli.plant import Precision

        pr = Precision(pr.dA, pr.dB[:, perm], pr.dC[perm, :], pr.dD[np.ix_(perm, perm)], pr.mode)
    r1 = certify(transformed_plant(plant, permute(plant.ss, perm), "perm", pr))
    assert r1.verdict == r0.verdict, r1.summary
    assert_bands_scale(r0, r1, 1.0)


def test_pole_clusters_in_json_for_a_rotated_rigid_body():
    """The JSON names each cluster near the origin/axis with its radius and classification.
    Truth: free_mass_flexible has a double pole at 0 (rigid body) and one damped mode."""
    plant = load_plant(plants_dir() / "free_mass_flexible.yaml")
    ss = rotate(plant.ss, np.random.default_rng(5))
    r = certify(transformed_plant(plant, ss, "rot"))
    assert r.verdict == "ni", r.summary
    d = json.loads(json.dumps(r.to_dict(), default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))
    clusters = d["pole_clusters"]
    origin = [c for c in clusters if abs(complex(*_pair(c["center"]))) <= c["radius"] + 1e-300]
    assert len(origin) == 1, clusters
    c = origin[0]
    n_members = len(c["members"]) if isinstance(c["members"], list) else int(c["members"])
    assert n_members == 2
    lam = np.linalg.eigvals(ss.A)
    near = np.sort(np.abs(lam))[:2]  # the two computed eigenvalues of the rigid-body pair
    assert c["radius"] >= near.max() and c["radius"] < 1e-3 * np.abs(lam).max()
    assert "origin" in c["classification"] and c["method"]


def _pair(v):
    if isinstance(v, (list, tuple)):
        return float(v[0]), float(v[1])
    if isinstance(v, dict):
        return float(v.get("re", 0.0)), float(v.get("im", 0.0))
    if isinstance(v, str):
        z = complex(v.replace(" ", ""))
        return z.real, z.imag
    return float(v), 0.0


# ------------------------------------------------------------------ generated physical plants
KINDS = ["chain", "close_modes", "lossless", "rigid", "velocity", "hidden"]


@st.composite
def physical_plants(draw, kind: str):
    """(kind, StateSpace, expected verdict) with the verdict known from physics."""
    u = lambda lo, hi: draw(st.floats(lo, hi, allow_nan=False, allow_infinity=False))
    if kind == "chain":  # grounded, damped, collocated (MIMO when two forces): strictly NI
        n = draw(st.integers(2, 4))
        ports = sorted(draw(st.sets(st.integers(0, n - 1), min_size=1, max_size=2)))
        ss = mass_spring_chain([u(0.2, 5) for _ in range(n)], [u(100, 5000) for _ in range(n)],
                               [u(0.05, 2) for _ in range(n)], ports)
        return kind, ss, "strictly_ni"
    if kind == "close_modes":  # 2x2, two modes 0.1-1 % apart, damped: strictly NI
        w0 = u(10, 1000)
        om = [w0, w0 * (1 + u(1e-3, 1e-2)), w0 * u(3, 10)]
        phi = np.array([[1.0, u(-1, 1), u(0.2, 1)], [u(-1, 1), 1.0, u(-1, 1)]])
        return kind, modal_plant(om, [u(1e-3, 0.05) for _ in om], phi), "strictly_ni"
    if kind == "lossless":
        om = sorted(u(1, 1000) for _ in range(draw(st.integers(1, 3))))
        phi = np.array([[u(0.3, 2) for _ in om] for _ in range(draw(st.integers(1, 2)))])
        return kind, modal_plant(om, np.zeros(len(om)), phi), "ni"  # SISO or 2x2, collocated
    if kind == "rigid":  # free mass + flexible appendage, damped or lossless: NI (double pole at 0)
        lossless = draw(st.booleans())
        return kind, rigid_flexible(u(0.5, 2), u(0.1, 1), u(100, 1000), 0.0 if lossless else u(0.05, 1)), "ni"
    if kind == "velocity":  # s G(s): positive real, not NI
        om = [u(10, 100), u(200, 2000)]
        return kind, modal_plant(om, [0.01, 0.01], np.ones((1, 2)), output="velocity"), "not_ni"
    base = modal_plant([u(10, 100), u(200, 2000)], [0.02, 0.01], np.array([[1.0, u(0.3, 1)]]))
    hid = append_hidden_mode(base, u(5, 3000), u(0.01, 0.3), draw(st.sampled_from(["uncontrollable", "unobservable"])))
    return kind, hid, "strictly_ni"  # G(s) unchanged; the realization is not minimal


TRANSFORMS = ["units", "rotate", "similarity", "permute"]
# no shrinking: a failing example is reported as drawn (shrinking re-runs certify hundreds of times)
NO_SHRINK = (Phase.explicit, Phase.reuse, Phase.generate)


@pytest.mark.parametrize("transform", TRANSFORMS)
@pytest.mark.parametrize("kind", KINDS)
def test_generated_physical_plants_under_transforms(kind, transform):
    """Every (kind, transform) pair is exercised; hypothesis draws the physical parameters."""

    @settings(max_examples=3, deadline=None, derandomize=True, phases=NO_SHRINK, database=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(physical_plants(kind), st.integers(0, 2 ** 31 - 1), st.floats(0, 6))
    def prop(plant, seed, log_cond):
        check_transform(plant, transform, seed, log_cond)

    prop()


def pbh_min(ss) -> float:
    """min over the eigenvalues l of A of sigma_min([lI - A, B]) and sigma_min([lI - A; C])."""
    out = np.inf
    for lam in np.linalg.eigvals(ss.A):
        X = lam * np.eye(ss.n_states) - ss.A
        for M in (np.hstack([X, ss.B]), np.vstack([X, ss.C])):
            out = min(out, np.linalg.svd(M, compute_uv=False)[-1])
    return float(out)


def check_transform(plant, transform: str, seed: int, log_cond: float) -> None:
    kind, ss, expected = plant
    r0 = certify(P(ss, kind))
    if expected == "not_ni":
        assert r0.verdict == "not_ni", r0.summary
    elif kind == "hidden":  # G(s) is NI and A is Hurwitz: not NI would be a false negative
        assert r0.verdict != "not_ni", r0.summary
        assert not check_named(r0, "minimal").passed
    else:
        assert r0.verdict in ({expected, "ni"} if expected == "strictly_ni" else {expected}), r0.summary
    rng = np.random.default_rng(seed)
    if transform == "units":
        r1 = certify(P(units_change(ss), kind + "_units"))
        assert r1.verdict == r0.verdict, r1.summary
        assert_bands_scale(r0, r1, TIME)
    elif transform == "permute":
        perm = rng.permutation(ss.n_inputs)
        r1 = certify(P(permute(ss, perm), kind + "_perm"))
        assert r1.verdict == r0.verdict, r1.summary
        assert_bands_scale(r0, r1, 1.0)
    elif transform == "rotate":
        ss1 = rotate(ss, rng)
        r1 = certify(P(ss1, kind + "_rot"))
        if kind == "rigid":  # the regression: must pass on every realization
            assert r1.verdict == "ni", r1.summary
        else:
            assert r1.verdict in allowed_after_similarity(r0.verdict), r1.summary
        if kind == "hidden":  # truth: PBH at some pole of the rotated floats is rank deficient to round-off
            assert pbh_min(ss1) < 1e-12 * np.linalg.norm(ss1.A, 2)
            assert not check_named(r1, "minimal").passed, "a rotated hidden mode must be reported"
    else:
        r1 = certify(P(similarity(ss, 10.0 ** log_cond, rng), kind + "_sim"))
        assert r1.verdict in allowed_after_similarity(r0.verdict), r1.summary


@settings(max_examples=12, deadline=None, derandomize=True, phases=NO_SHRINK)
@given(st.floats(0.5, 2), st.floats(0.1, 1), st.floats(100, 1000), st.sampled_from([0.0, 0.3]),
       st.integers(0, 2 ** 31 - 1), st.sampled_from([1.0, -1.0]))
def test_rigid_body_rotated_coordinates_every_realization(m1, m2, k, c, seed, sign):
    """The issue's failing case, generated: a rigid body + flexible mode in rotated coordinates.
    sign = -1 (C -> -C): lim s^2 G = -1/(m1 + m2) < 0, not NI (closed form)."""
    ss = rigid_flexible(m1, m2, k, c)
    ss = type(ss)(ss.A, ss.B, sign * ss.C, ss.D)
    r = certify(P(rotate(ss, np.random.default_rng(seed)), "rigid_rot"))
    assert r.verdict == ("ni" if sign > 0 else "not_ni"), r.summary


# ------------------------------------------------------------------ the machine
THREADS_PLANTS = ["free_mass_flexible", "noncollocated_chain2", "mems_2dof"]


def _cli_json(name: str, tmp_path, env_extra: dict) -> dict:
    out = tmp_path / f"{name}_{'_'.join(env_extra.values()) or 'default'}.json"
    env = {k: v for k, v in os.environ.items() if not k.startswith("OPENBLAS_")}
    env.update(env_extra)
    p = subprocess.run([sys.executable, "-m", "higs_cli", "certify", name, "--json", str(out)], env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode in (0, 1), p.stderr
    return json.loads(out.read_text())


_DEFAULT_RUNS: dict[str, dict] = {}


def _other_coretype() -> dict:
    """An OpenBLAS kernel set other than the one this CPU gets by default (DYNAMIC_ARCH builds)."""
    try:
        flags = open("/proc/cpuinfo").read()
    except OSError:
        return {}
    if " avx512f" in flags:
        return {"OPENBLAS_CORETYPE": "Haswell"}
    if " avx2" in flags:
        return {"OPENBLAS_CORETYPE": "Sandybridge"}
    return {}


@pytest.mark.parametrize("env_extra", [{"OPENBLAS_NUM_THREADS": "1"}, _other_coretype()],
                         ids=["one_thread", "other_coretype"])
def test_same_verdicts_whatever_the_blas(tmp_path, env_extra):
    if not env_extra:
        pytest.skip("no other OpenBLAS core type known for this CPU")
    for name in THREADS_PLANTS:
        if name not in _DEFAULT_RUNS:  # the default-environment run is shared by both cases
            _DEFAULT_RUNS[name] = _cli_json(name, tmp_path, {})
        d0 = _DEFAULT_RUNS[name]
        d1 = _cli_json(name, tmp_path, env_extra)
        assert d0["verdict"] == d1["verdict"], name
        b0, b1 = d0["violation_bands"], d1["violation_bands"]
        assert len(b0) == len(b1), name
        for a, b in zip(b0, b1):
            for key in ("lo_rad_s", "hi_rad_s"):
                assert (a[key] is None) == (b[key] is None), (name, a, b)
                if a[key] is not None:
                    assert abs(a[key] - b[key]) <= RTOL_EDGE * abs(a[key]), (name, a, b)
