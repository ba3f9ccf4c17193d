"""The O(n^3) kernels of certify at scale, each against a second method or a closed form.

- per-pole spectral projectors from eigenvectors (``cluster_projector``) against the ordered Schur
  form (``schur_cluster``), on plants with near-repeated poles and with hidden modes;
- the minimality (PBH) measures and verdicts computed both ways;
- lossless residues against their closed form phi phi^T / (2 w);
- the Hessenberg solves and the evaluator of H(w) (and its round-off radius) against dense LU solves.
"""

from __future__ import annotations

import numpy as np
import pytest

from higs_cli.lti.models import modal_plant
from higs_cli.ni import stability
from higs_cli.ni.bands import DENSE_MAX_STATES, Evaluator
from higs_cli.ni.checks import HIDDEN_FACTOR, structural_checks
from higs_cli.ni.hessenberg import hessenberg_solve
from higs_cli.ni.poles import classify_poles, cluster_projector, schur_cluster
from higs_cli.ni.scaling import modal_coordinates
from higs_cli.plant import StateSpace

_EPS = np.finfo(float).eps


def _plant(seed: int, *, hidden: bool = False, near: bool = True, mix: bool = True,
           modes: int = 9) -> tuple[StateSpace, float]:
    """Collocated modal plant, optionally with a near-repeated pair, an uncontrollable mode and a
    dense similarity; returns it and the frequency of the hidden mode (0 if none)."""
    rng = np.random.default_rng(seed)
    omega = np.sort(10 ** rng.uniform(0, 3, modes))
    if near:  # two poles 1e-7 apart (relative): separate clusters with a small gap
        omega = np.sort(np.concatenate([omega, [omega[4] * (1 + 1e-7)]]))
    zeta = 10 ** rng.uniform(-3, -1, omega.size)
    phi = rng.normal(size=(3, omega.size))
    phi_in = phi.copy()
    w_hidden = 0.0
    if hidden:
        j = omega.size // 2
        phi_in[:, j] = 0.0  # the mode is not driven by any input: uncontrollable, still observable
        w_hidden = float(omega[j])
    ss = modal_plant(omega, zeta, phi_in, phi)
    if mix:
        T = np.eye(ss.n_states) + 0.3 * rng.normal(size=(ss.n_states, ss.n_states)) / np.sqrt(ss.n_states)
        Ti = np.linalg.inv(T)
        ss = StateSpace(Ti @ ss.A @ T, Ti @ ss.B, ss.C @ T, ss.D)
    return ss, w_hidden


def _schur_projector(ps, members):
    return schur_cluster(ps.Ab, ps.poles, list(members))


@pytest.mark.parametrize("seed", range(4))
def test_eigenvector_projector_matches_ordered_schur(seed):
    ss, _ = _plant(seed, hidden=seed % 2 == 1)
    ps = classify_poles(ss.A)
    nA = np.linalg.norm(ps.Ab, 2)
    checked = 0
    for c in ps.clusters:
        if len(c.members) != 1:
            continue
        T11, Z1, L, pn = cluster_projector(ps, list(c.members))
        ref = _schur_projector(ps, c.members)
        assert ref is not None
        T11r, Z1r, Lr, pnr = ref
        P, Pr = Z1 @ L, Z1r @ Lr
        others = np.delete(ps.poles, list(c.members))
        gap = float(np.min(np.abs(others - c.center)))
        # both are backward stable: each is off by ~eps ||A|| ||P||^2 / gap (first order)
        tol = 1e3 * ss.n_states * _EPS * nA * pnr ** 2 / gap
        assert np.linalg.norm(P - Pr, 2) <= tol * np.linalg.norm(Pr, 2)
        assert abs(pn - pnr) <= tol * pnr
        assert abs(T11[0, 0] - T11r[0, 0]) <= 1e3 * _EPS * nA * pnr
        assert abs(np.trace(L @ Z1) - 1) <= 1e-12  # a projector: L Z1 = 1
        checked += 1
    assert checked == len(ps.clusters)  # the near pair stays two simple poles


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("hidden", [False, True])
def test_pbh_measures_and_verdict_same_as_with_schur(seed, hidden, monkeypatch):
    ss, w_hidden = _plant(seed, hidden=hidden)
    co = modal_coordinates(ss.A, ss.B, ss.C)
    ps = classify_poles(ss.A)
    new = stability.hidden_modes(ps, ss.B, ss.C)
    st_new = structural_checks(ss, co.T, co.Tinv, co.blocks)
    monkeypatch.setattr(stability, "cluster_projector", _schur_projector)
    old = stability.hidden_modes(ps, ss.B, ss.C)
    st_old = structural_checks(ss, co.T, co.Tinv, co.blocks)
    assert len(new) == len(old) == ss.n_states // 2
    for (c1, ctr1, obs1, lvl1), (c0, ctr0, obs0, lvl0) in zip(new, old):
        assert c1 == c0
        assert abs(lvl1 - lvl0) <= 1e-6 * lvl0
        for a, b in ((ctr1, ctr0), (obs1, obs0)):
            if b > HIDDEN_FACTOR * lvl0:  # visible: the same number to round-off of the subspace
                assert abs(a - b) <= 1e-6 * b
            else:  # hidden: both at round-off level
                assert a <= HIDDEN_FACTOR * lvl1
    assert st_new.minimal == st_old.minimal == (not hidden)
    det_new = next(c.detail for c in st_new.checks if c.name == "minimal")
    if hidden:  # the uncontrollable mode is the one found, by either method
        hid = [h for h in new if min(h[1], h[2]) <= HIDDEN_FACTOR * h[3]]
        assert len(hid) == 1 and abs(abs(hid[0][0]) - w_hidden) <= 1e-6 * w_hidden
        assert "uncontrollable" in det_new
        assert hid[0][2] > HIDDEN_FACTOR * hid[0][3]  # observable


def test_lossless_residues_closed_form():
    # G = sum phi_i phi_i^T / (s^2 + w_i^2): the residue at j w_i is phi_i phi_i^T / (2 j w_i), so
    # j * residue = phi_i phi_i^T / (2 w_i), Hermitian PSD
    rng = np.random.default_rng(11)
    omega = np.sort(10 ** rng.uniform(0, 3, 8))
    phi = rng.normal(size=(3, 8))
    ss = modal_plant(omega, np.zeros(8), phi)
    ps = classify_poles(ss.A)
    Bb, Cb = ss.B / ps.d[:, None], ss.C * ps.d[None, :]
    axis = [c for c in ps.of("imaginary_axis") if c.center.imag > 0]
    assert len(axis) == 8
    for c in axis:
        R, rad, _ = stability._residue(ps, Bb, Cb, c.members, 0)
        i = int(np.argmin(np.abs(omega - c.center.imag)))
        ref = np.outer(phi[:, i], phi[:, i]) / (2 * omega[i])
        assert np.linalg.norm(1j * R - ref, 2) <= 1e-10 * np.linalg.norm(ref, 2)
        assert rad < 1e-8 * np.linalg.norm(ref, 2)
    ax = stability.axis_checks(ss.A, ss.B, ss.C)
    assert not ax.causes and len(ax.axis_freqs) == 8
    # one wrong-sign mode (output -phi): found at its frequency
    phi_out = phi.copy()
    phi_out[:, 3] *= -1
    ax2 = stability.axis_checks(*(lambda s: (s.A, s.B, s.C))(modal_plant(omega, np.zeros(8), phi, phi_out)))
    assert len(ax2.causes) == 1 and f"{omega[3]:.6g}" in ax2.causes[0]


@pytest.mark.parametrize("kind", ["dense", "blocks", "triangular"])
def test_hessenberg_solve_against_lu(kind):
    from scipy.linalg import block_diag, hessenberg

    rng = np.random.default_rng(2)
    n, m = 70, 3
    A = {"dense": rng.normal(size=(n, n)), "blocks": block_diag(*[rng.normal(size=(2, 2)) for _ in range(n // 2)]),
         "triangular": np.triu(rng.normal(size=(n, n)))}[kind]
    H = hessenberg(A)
    R = rng.normal(size=(n, m)) + 1j * rng.normal(size=(n, m))
    s = 1j * np.linspace(-4, 4, 13)
    s[6] = H[10, 10] if kind == "triangular" else s[6]  # exactly singular there
    X = hessenberg_solve(H, s, R)
    for k in range(s.size):
        if kind == "triangular" and k == 6:
            assert np.all(np.isnan(X[k]))
            continue
        Xr = np.linalg.solve(s[k] * np.eye(n) - H, R)
        assert np.linalg.norm(X[k] - Xr) <= 1e-10 * np.linalg.norm(Xr)


def test_hessenberg_solve_one_right_hand_side_per_shift():
    """The refinement's form: R_k differs per shift; each solve matches LAPACK's LU."""
    from scipy.linalg import hessenberg

    rng = np.random.default_rng(4)
    n, m, nf = 70, 2, 9
    H = hessenberg(rng.normal(size=(n, n)))
    R = rng.normal(size=(nf, n, m)) + 1j * rng.normal(size=(nf, n, m))
    s = 1j * np.linspace(-4, 4, nf)
    X = hessenberg_solve(H, s, R)
    for k in range(nf):
        Xr = np.linalg.solve(s[k] * np.eye(n) - H, R[k])
        assert np.linalg.norm(X[k] - Xr) <= 1e-10 * np.linalg.norm(Xr)


@pytest.mark.parametrize("mix", [False, True])
@pytest.mark.parametrize("modes", [10, 40])
def test_evaluator_against_dense_solves(mix, modes):
    # 20 states: LAPACK LU per frequency; 80 states (> DENSE_MAX_STATES): the Hessenberg elimination
    ss, _ = _plant(5, near=False, mix=mix, modes=modes)
    assert (ss.n_states > DENSE_MAX_STATES) == (modes == 40)
    ev = Evaluator(ss, np.linalg.eigvals(ss.A))
    w = np.logspace(-1, 4, 37)
    Hs, tol = ev.herm(w)
    rd = ev.data_radius(w)
    ev_direct = Evaluator(ss, np.linalg.eigvals(ss.A))
    for k, x in enumerate(w):
        M = 1j * x * np.eye(ss.n_states) - ss.A
        X = np.linalg.solve(M, ss.B)
        Z = np.linalg.solve(M.T, ss.C.T).T
        G = ss.C @ X + ss.D
        H = 1j * (G - G.conj().T)
        scale = np.linalg.norm(ss.C) * np.linalg.norm(X)
        # two backward-stable evaluations: they differ by a few eps cond-level units of ||C|| ||X||
        assert np.linalg.norm(Hs[k] - H, 2) <= max(tol[k], 1e-9 * scale)
        E = (_EPS * np.abs(ss.C) @ np.abs(X) + np.abs(Z) @ (_EPS * np.abs(ss.A)) @ np.abs(X)
             + np.abs(Z) @ (_EPS * np.abs(ss.B)))
        assert abs(rd[k] - 2 * np.linalg.norm(E, 2)) <= 1e-6 * rd[k]
        # the LU path used (large plants) before the Hessenberg form exists gives the same radius
        assert abs(ev_direct.data_radius(np.array([x]))[0] - rd[k]) <= 1e-6 * rd[k]
    assert (ev_direct._hess is None) == (ss.n_states > DENSE_MAX_STATES)
