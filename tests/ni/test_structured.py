"""The structured frequency test (higs_cli.ni.structured) against the dense one (the even pencil).

Truth: the partial fractions of G and their Loewner-order enclosure are checked against a direct
solve of C (jwI - A)^-1 B in the given coordinates (an independent evaluation); the verdicts, bands and
crossings of the structured path are checked against the even-pencil path on random modal plants
(collocated: NI by construction; with a flipped mode or a velocity output: not NI), seen through
random similarity transforms, on block-diagonal plants with permuted states, and on the bundled plants.
"""

from __future__ import annotations

import numpy as np
import pytest

from higs_cli.lti.models import modal_plant, random_collocated_modal
from higs_cli.lti.structure import block_indices, diagonal_blocks
from higs_cli.ni.core import certify_ss
from higs_cli.ni.scaling import modal_coordinates
from higs_cli.ni.structured import _enclosure, lam_min, partial_fractions, structured_candidates
from higs_cli.plant import StateSpace
from tests.ni.physics_plants import similarity


def direct_lam_min(ss: StateSpace, w: np.ndarray) -> np.ndarray:
    """lambda_min(j(G - G*)) by an LU solve with jwI - A per frequency, in the given coordinates."""
    out = []
    for x in w:
        G = ss.C @ np.linalg.solve(1j * x * np.eye(ss.n_states) - ss.A, ss.B) + ss.D
        out.append(np.linalg.eigvalsh(1j * (G - G.conj().T))[0])
    return np.array(out)


def verdict(core: dict) -> str:
    """certify's verdict rule for a model without precision or data (core.certify)."""
    if core["is_ni"] and core["undecided"]:
        return "undecided"
    if core["is_ni"]:
        return "strictly_ni" if core["strict"] else "ni"
    return "not_ni"


def assert_same(ss: StateSpace, label: str, *, want_structured: bool = True):
    a, b = certify_ss(ss, want_lmi=False), certify_ss(ss, want_lmi=False, structured=False)
    how = next(c.detail for c in a["checks"] if c.name.startswith("j(G - G*)"))
    if want_structured:
        assert "modal-covering" in how, (label, how)
    assert verdict(a) == verdict(b), (label, verdict(a), verdict(b))
    assert len(a["bands"]) == len(b["bands"]), label
    # an edge is compared where both paths decide it: the grids differ, and a pencil candidate that
    # falls on the root itself (lambda_min within round-off there) can leave an edge undecided that
    # the covering's bracketing points decide (seen once in these seeds); both then report the band
    decided = 0
    for x, y in zip(a["bands"], b["bands"]):
        for u, v in ((x.lo_rad_s, y.lo_rad_s), (x.hi_rad_s, y.hi_rad_s)):
            if u is not None and v is not None:
                assert u == pytest.approx(v, rel=1e-6, abs=0.0), label
                decided += 1
    assert decided >= sum((x.lo_rad_s is not None) + (x.hi_rad_s is not None) for x in b["bands"]) - 2, label
    return verdict(a)


def flipped(rng: np.random.Generator, n_modes: int, m: int) -> StateSpace:
    """A collocated modal plant with one mode's output sign flipped (not NI at that mode)."""
    ss = random_collocated_modal(rng, n_modes, m, omega_range=(1.0, 1e3), zeta_range=(1e-3, 0.05))
    C = ss.C.copy()
    k = 2 * int(rng.integers(n_modes))
    C[:, k] = -C[:, k]
    return StateSpace(ss.A, ss.B, C, ss.D)


@pytest.mark.parametrize("seed", range(4))
def test_partial_fractions_match_a_direct_solve(seed):
    """lambda_min(H(w)) from the residues equals the direct solve: to 1e-12 of ||G|| from the blocks of a
    block-diagonal A, and within the stated error bound after a similarity (cond 1e3, a modal basis
    of a dense A, whose off-block round-off the bound carries)."""
    from higs_cli.ni.structured import _interval_bounds

    rng = np.random.default_rng(seed)
    base = random_collocated_modal(rng, 6, 2, omega_range=(1.0, 1e3), zeta_range=(1e-3, 0.1))
    w = np.logspace(-1, 4, 40)
    for ss, tight in ((base, True), (similarity(base, 1e3, rng), False)):
        pf = partial_fractions(ss, modal_coordinates(ss.A, ss.B, ss.C))
        assert (pf.off is None) == tight
        ref = direct_lam_min(ss, w)
        err = np.abs(lam_min(pf, w) - ref)
        gnorm = np.array([np.linalg.norm(ss.C @ np.linalg.solve(1j * x * np.eye(ss.n_states) - ss.A, ss.B)) for x in w])
        if tight:
            assert np.all(err <= 1e-12 * gnorm)
        bound = _interval_bounds(pf, w, w)[1]
        assert np.all(err <= bound + 1e-13 * gnorm)  # the direct solve's own error is ~ eps cond ||G||


@pytest.mark.parametrize("seed", range(4))
def test_enclosure_holds_at_every_point_of_the_interval(seed):
    """lambda_min(H(w)) (direct solve) lies in [lambda_min(M_lo), lambda_min(M_hi)] at 25 points of
    each of 60 random intervals, for NI and for sign-flipped plants."""
    rng = np.random.default_rng(100 + seed)
    ss = flipped(rng, 5, 2) if seed % 2 else random_collocated_modal(rng, 5, 2, omega_range=(1.0, 1e3))
    pf = partial_fractions(ss, modal_coordinates(ss.A, ss.B, ss.C))
    a = 10 ** rng.uniform(-1, 3.5, 60)
    b = a * (1 + 10 ** rng.uniform(-4, 0, 60))
    lo, hi = _enclosure(pf, a, b)
    for k in range(a.size):
        v = direct_lam_min(ss, np.linspace(a[k], b[k], 25))
        tol = 1e-9 * max(np.abs(v).max(), abs(lo[k]), abs(hi[k]))
        assert np.all(v >= lo[k] - tol) and np.all(v <= hi[k] + tol), k


def test_diagonal_blocks_finds_a_permuted_block_structure():
    """Three blocks (2, 1, 3 states) with their states interleaved: the components are the blocks."""
    rng = np.random.default_rng(3)
    A = np.zeros((6, 6))
    groups = [np.array([4, 0]), np.array([2]), np.array([5, 1, 3])]
    for g in groups:
        A[np.ix_(g, g)] = rng.normal(size=(g.size, g.size))
    ncomp, label = diagonal_blocks(A)
    assert ncomp == 3
    assert sorted(tuple(b) for b in block_indices(label)) == sorted(tuple(sorted(g)) for g in groups)
    assert diagonal_blocks(rng.normal(size=(5, 5)))[0] == 1


@pytest.mark.parametrize("seed", range(6))
def test_random_modal_plants_same_verdict(seed):
    """Collocated modal plants (NI) and their sign-flipped versions (not NI), SISO and 3x3, as given
    (block diagonal) and after a random similarity with cond 1e2 (dense): both paths agree."""
    rng = np.random.default_rng(seed)
    m = 1 if seed % 2 == 0 else 3
    ni = random_collocated_modal(rng, 8, m, omega_range=(1.0, 1e4), zeta_range=(1e-3, 0.05))
    bad = flipped(rng, 8, m)
    seen = set()
    for ss, truth in ((ni, ("strictly_ni", "ni")), (bad, ("not_ni",))):
        # as given the blocks of A decide (exact); after the similarity the modal basis does, and where
        # its bounded round-off cannot decide, the pencil (the verdict is the same either way)
        for real, exact in ((ss, True), (similarity(ss, 1e2, rng), False)):
            seen.add(assert_same(real, f"seed {seed}", want_structured=exact))
            assert verdict(certify_ss(real, want_lmi=False)) in truth
    assert "not_ni" in seen and seen & {"strictly_ni", "ni"}


@pytest.mark.parametrize("seed", range(3))
def test_velocity_outputs_same_bands(seed):
    """s G(s) of a collocated plant (velocity outputs, not NI): the same bands and edges both ways."""
    rng = np.random.default_rng(50 + seed)
    omega = np.sort(10 ** rng.uniform(0, 3, 5))
    ss = modal_plant(omega, np.full(5, 0.02), rng.normal(size=(1, 5)), output="velocity")
    assert assert_same(ss, f"velocity {seed}") == "not_ni"
    assert assert_same(similarity(ss, 10.0, rng), f"velocity rotated {seed}") == "not_ni"


def test_fom_like_block_diagonal_plant():
    """Penzl's FOM structure at 46 states: three rotation blocks [[-1, w], [-w, -1]] and 40 real poles,
    C = B^T. The rotation blocks make it not NI (a phase-rotated mode); the structured path takes the
    blocks of A itself (no modal basis), and agrees with the pencil on bands and edges."""
    A = np.zeros((46, 46))
    for k, w in enumerate((100.0, 200.0, 400.0)):
        A[2 * k:2 * k + 2, 2 * k:2 * k + 2] = [[-1.0, w], [-w, -1.0]]
    A[6:, 6:] = -np.diag(np.arange(1.0, 41.0))
    B = np.concatenate([np.full(6, 10.0), np.ones(40)])[:, None]
    ss = StateSpace(A, B, B.T.copy(), np.zeros((1, 1)))
    assert structured_candidates(ss, None)[0] is not None  # from the blocks of A, without coordinates
    assert assert_same(ss, "fom-like") == "not_ni"


def test_bundled_plants_same_verdict():
    """Every bundled state-space plant: the same verdict, bands and edges both ways."""
    from higs_cli.api import as_plant
    from higs_cli.data import plants_dir

    names = sorted(p.stem for p in plants_dir().glob("*.yaml"))
    assert names
    done = 0
    for name in names:
        pl = as_plant(name)
        if pl.ss is None or not pl.is_square:
            continue
        assert_same(pl.ss, name, want_structured=False)
        done += 1
    assert done >= 10
