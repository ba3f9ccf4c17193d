"""Shared pieces of the `higs fit` round-trip tests: cached cases and fits, and checks against the truth.

Imported as a plain module by test_roundtrip.py and test_pole_oracles.py (one cache per session).
"""

from __future__ import annotations

import sys
from functools import lru_cache
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import frd_cases as F  # noqa: E402

from higs_cli.fit import fit_frd  # noqa: E402

SIGMA = F.SIGMA
NI_VERDICTS = ("ni", "strictly_ni")
ROUND_TRIP = F.STRICT_LIBRARY + ("mems_nearby_ni",)


@lru_cache(maxsize=None)
def case(name: str) -> F.Case:
    if name == "mems_nearby_ni":
        return F.mems_case()
    if name == "mems_delay":
        return F.mems_case(F.DELAY_S)
    if name == "free_mass_flexible":  # rigid body: the data start well below the 44.7 rad/s mode
        return F.make_case(name, F.library_model(name), 1.0, 1000.0)
    return F.library_case(name)


@lru_cache(maxsize=None)
def fitted(name: str, modes: int | None = -1):
    """The fit of a case's noisy data; ``modes=-1``: the true number of modes."""
    c = case(name)
    return fit_frd(c.frd(), modes=len(c.modes) if modes == -1 else modes, name=f"{name}_fit")


@lru_cache(maxsize=None)
def bundled_beam():
    """frd_beam_measured as a user has it (data only, 400 points, noise-free) and its fit."""
    from higs_cli.data import plants_dir
    from higs_cli.io.files import load_plant

    frd = load_plant(plants_dir() / "frd_beam_measured.yaml").frd
    return frd, fit_frd(frd, modes=5)


# ------------------------------------------------------------------ independent checks of a model
def model_modes(res) -> list[tuple[float, float]]:
    """Resonances of the fitted state-space model itself (not its self-reported pole list)."""
    return F.true_modes(res.plant.ss.A)


def match(true: list[tuple[float, float]], found: list[tuple[float, float]]) -> list[tuple[int, int]]:
    """One-to-one assignment of true modes to found ones, nearest in log frequency."""
    from scipy.optimize import linear_sum_assignment

    assert len(found) >= len(true), f"{len(found)} modes found for {len(true)} true ones: {found}"
    cost = np.abs(np.log(np.array([f for f, _ in found])[None, :] / np.array([t for t, _ in true])[:, None]))
    rows, cols = linear_sum_assignment(cost)
    return list(zip(rows.tolist(), cols.tolist()))


def assert_modes_match(true, found, dw: float = 0.005, dz: float = 0.2, what: str = "fit") -> None:
    for i, j in match(true, found):
        (wt, zt), (wf, zf) = true[i], found[j]
        assert abs(wf - wt) / wt <= dw, f"{what}: mode at {wt:.6g} rad/s found at {wf:.6g} (> {dw:.1%})"
        assert abs(zf - zt) / zt <= dz, f"{what}: mode at {wt:.6g} rad/s, zeta {zt:.4g} found as {zf:.4g} (> {dz:.0%})"


def assert_ni_model(res) -> None:
    """The fit's own certify verdict, then an independent look: stable, D = D^T, dense-sweep NI."""
    assert res.certify.verdict in NI_VERDICTS, res.certify.summary
    ss = res.plant.ss
    assert np.all(np.linalg.eigvals(ss.A).real <= 1e-9 * np.abs(np.linalg.eigvals(ss.A)).max())
    assert np.allclose(ss.D, ss.D.T, rtol=0, atol=1e-12 * (1 + np.abs(ss.D).max()))
    w = res.plant.frd.omega_rad_s
    dense = np.geomspace(w[0] / 100, w[-1] * 100, 3000)
    modes = [f for f, _ in model_modes(res)]
    dense = np.sort(np.concatenate([dense] + [m * (1 + np.linspace(-0.05, 0.05, 41)) for m in modes]))
    G = F.response(ss, dense)
    lam = F.lam_min(G)
    norm = np.linalg.norm(G, axis=(1, 2))
    worst = int(np.argmin(lam / norm))
    assert lam[worst] >= -1e-8 * norm[worst], f"model not NI at {dense[worst]:.6g} rad/s: {lam[worst]:.3g}"


def relative_misfit(G_model: np.ndarray, G_ref: np.ndarray) -> np.ndarray:
    return np.abs(G_model - G_ref) / np.abs(G_ref)


def point_misfit(G_model: np.ndarray, G_ref: np.ndarray) -> np.ndarray:
    """Per frequency, all channels together: ``||G_model - G_ref||_F / ||G_ref||_F``."""
    return np.linalg.norm(G_model - G_ref, axis=(1, 2)) / np.linalg.norm(G_ref, axis=(1, 2))


def assert_bands_named(c: F.Case, bands: list[dict], must_exist: bool) -> None:
    """Reported not-NI bands against the truth's own lambda_min on the data grid.

    ``clear_bad``: the true response violates NI by more than 7 SIGMA ||G||_F (the noise moves
    lambda_min by about sqrt(2) SIGMA ||G||, so 5 noise standard deviations); ``clear_ok``: NI by
    that margin. Every clear_bad point lies in a reported band; no clear_ok point lies inside one.
    """
    lam = c.lam_min_true
    thr = 7 * SIGMA * np.linalg.norm(c.clean, axis=(1, 2))
    w = c.omega
    inside = np.zeros(w.size, bool)
    strictly = np.zeros(w.size, bool)
    for b in bands:
        assert b["worst"] < 0, b
        hi = np.inf if b["hi_rad_s"] is None else b["hi_rad_s"]
        assert b["lo_rad_s"] <= hi
        inside |= (w >= b["lo_rad_s"] * (1 - 1e-9)) & (w <= hi * (1 + 1e-9))
        strictly |= (w > b["lo_rad_s"]) & (w < hi)
    bad, ok = lam < -thr, lam > thr
    if must_exist:
        assert bad.any(), "test data: no clear NI violation in the true response"
    missed = bad & ~inside
    assert not missed.any(), f"true violation not named at {w[missed][:5]} rad/s; bands {bands}"
    wrong = ok & strictly
    assert not wrong.any(), f"band reported where the true data are clearly NI: {w[wrong][:5]} rad/s; {bands}"
