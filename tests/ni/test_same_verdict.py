"""Issue 21: the same verdict on every CPU, and no `not_ni` without a witness beyond its radius.

Truth: the rotated 2-mass chain is strictly NI by construction (a sum of collocated damped modes,
checked in closed form below; an orthogonal change of coordinates keeps G(s)). Its rounded floats
have CB + B^T C^T ~ -5e-16 where the exact value is 0, so far above the poles lambda_min is ~ -5e-24
at 1e8 rad/s, three orders below the 1/w term's own uncertainty: never a confident violation.
"""

from __future__ import annotations

import numpy as np
import pytest

from higs_cli.ni import certify
from higs_cli.plant import StateSpace
from tests.ni.physics_plants import P, append_hidden_mode


def chain() -> StateSpace:
    """A = blockdiag([0 1; -100 -0.4], [0 1; -4e4 -4]), B = [0 1 0 0.3]^T, C = [1 0 0.3 0]."""
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    A[1, 0], A[1, 1], A[3, 2], A[3, 3] = -100.0, -0.4, -4e4, -4.0
    return StateSpace(A, np.array([[0.0], [1.0], [0.0], [0.3]]), np.array([[1.0, 0.0, 0.3, 0.0]]), np.zeros((1, 1)))


def rotated(ss: StateSpace, seed: int) -> StateSpace:
    """The issue's recipe: T = U V^T from two QR factors, A' = T^T A T, B' = T^T B, C' = C T."""
    rng = np.random.default_rng(seed)
    n = ss.n_states
    U, _ = np.linalg.qr(rng.normal(size=(n, n)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    T = U @ V.T
    return StateSpace(T.T @ ss.A @ T, T.T @ ss.B, ss.C @ T, ss.D.copy())


def test_chain_is_strictly_ni_in_closed_form():
    """Oracle: G = 1/(s^2 + 0.4 s + 100) + 0.09/(s^2 + 4 s + 4e4); each term has -Im G(jw) > 0."""
    w = np.logspace(-3, 10, 4000)
    s = 1j * w
    G = 1 / (s * s + 0.4 * s + 100) + 0.09 / (s * s + 4 * s + 4e4)
    assert np.all(-G.imag > 0)
    ss = chain()
    Gs = (ss.C @ np.linalg.solve(s[:, None, None] * np.eye(4) - ss.A, ss.B)).ravel()
    np.testing.assert_allclose(Gs, G, rtol=1e-12)
    assert certify(P(ss, "chain")).verdict == "strictly_ni"


@pytest.mark.parametrize("hidden", [False, True], ids=["chain", "chain+uncontrollable"])
def test_rotated_chain_is_never_not_ni(hidden):
    """Seeds 0..20 of the issue's rotation (and the chain with an uncontrollable damped mode at 30 rad/s,
    zeta 0.05, which G(s) does not see): `strictly_ni` or `ni` on every seed, on every back-end."""
    base = append_hidden_mode(chain(), 30.0, 0.05, "uncontrollable") if hidden else chain()
    for seed in range(21):
        ss = rotated(base, seed)
        # the floats as given: the 1/w term is round-off (|CB + B^T C^T| ~ eps), the 1/w^3 term is > 0
        q = float((ss.C @ ss.B + (ss.C @ ss.B).T)[0, 0])
        assert abs(q) < 1e3 * np.finfo(float).eps
        r = certify(P(ss, f"chain_rot{seed}"))
        assert r.verdict in ("strictly_ni", "ni"), (seed, r.summary)
        assert not r.violation_bands


def test_rotated_lossless_rigid_plants_are_ni():
    """A free mass with a lossless flexible appendage, orthogonally rotated: NI by physics (positive
    mass, collocated force and position), so `ni` on every draw. The computed residue of the lossless
    mode is Hermitian only to round-off; its radius must cover the eigensolver's backward error (the
    skew part reached 3.8x the earlier radius over 300 such draws)."""
    from tests.ni.physics_plants import rigid_flexible, rotate

    rng = np.random.default_rng(0)
    for t in range(60):
        ss = rigid_flexible(rng.uniform(0.5, 2), rng.uniform(0.1, 1), rng.uniform(100, 1000), 0.0)
        r = certify(P(rotate(ss, np.random.default_rng(t)), f"rigid_rot{t}"))
        assert r.verdict == "ni", (t, r.summary)


from tests.conftest import REAL_MODELS  # noqa: E402


@pytest.mark.parametrize("name", ["iss", "iss_colloc"])
def test_modal_benchmark_is_minimal(name):
    """The ISS 1R model (270 states, modal 2x2 blocks, some modes 7e-8 rad/s apart in different blocks)
    is minimal. Oracle, per block (the blocks are exactly decoupled, so eps-perturbations of the entries
    cannot couple them): sigma_min of the PBH matrices [lambda I - A_k, B_k] and [lambda I - A_k; C_k] at
    the block's eigenvalues is > 0 and moves by < 1e-3 of itself when every entry moves by one ulp: the
    data decide it. Read from ../shared/real_models (not in the project); skipped where it is absent."""
    from scipy.sparse.csgraph import connected_components

    from higs_cli.io.files import load_plant

    path = REAL_MODELS / f"{name}.yaml"
    if not path.exists():
        pytest.skip(f"{path} not present")
    ss = load_plant(path).ss
    rng = np.random.default_rng(0)
    ulp = lambda M: M * (1 + np.finfo(float).eps * rng.choice([-1.0, 1.0], size=M.shape))  # noqa: E731
    ncomp, label = connected_components((ss.A != 0) | (ss.A.T != 0), directed=False)
    assert ncomp == ss.n_states // 2  # 135 decoupled 2x2 blocks
    for k in range(ncomp):
        idx = np.where(label == k)[0]
        Ak, Bk, Ck = ss.A[np.ix_(idx, idx)], ss.B[idx], ss.C[:, idx]
        Ap, Bp, Cp = ulp(Ak), ulp(Bk), ulp(Ck)
        for lam, lp in zip(np.sort_complex(np.linalg.eigvals(Ak)), np.sort_complex(np.linalg.eigvals(Ap))):
            for M, Mp in ((np.hstack([lam * np.eye(2) - Ak, Bk]), np.hstack([lp * np.eye(2) - Ap, Bp])),
                          (np.vstack([lam * np.eye(2) - Ak, Ck]), np.vstack([lp * np.eye(2) - Ap, Cp]))):
                s0, s1 = (np.linalg.svd(X, compute_uv=False)[-1] for X in (M, Mp))
                assert s0 > 0 and abs(s1 - s0) < 1e-3 * s0
    r = certify(P(ss, name))
    assert r.check("minimal").passed, r.check("minimal").detail
