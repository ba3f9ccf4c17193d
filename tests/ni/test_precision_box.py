"""Issue 21: the precision box decided in both directions, and close modes kept strictly NI.

Oracles: closed-form Markov terms with a Frobenius perturbation bound written here (Weyl's
inequality), and the modal decomposition of a two-mass plant (orthogonal mode shapes, positive damping).
"""

from __future__ import annotations

import numpy as np
import pytest

from higs_cli.lti.models import modal_plant
from higs_cli.ni import certify
from tests.ni.test_adversarial import SS, P, _box


def test_indefinite_cb_beyond_the_whole_box_is_not_ni():
    """C'B = S with S + S^T = +-0.0706 (a velocity feed-through into a collocated 2-mode plant),
    uniform precision 3e-3. Every B', C' in the box moves CB + B^T C^T by at most
    2 (||dC|| ||B|| + ||C|| ||dB|| + ||dC|| ||dB||) (Frobenius) < 0.0706, so by Weyl no plant in the box
    has C'B' + B'^T C'^T >= 0, which NI needs: `not_ni`, proven for the whole box."""
    phi = np.array([[1.0, 0.5], [0.3, 1.0]])
    base = modal_plant([10.0, 100.0], [0.02, 0.01], phi)
    Vv = np.array([[0.0, 0.0706], [0.0, 0.0]]) @ np.linalg.inv(phi.T)
    C = base.C.copy()
    C[:, 1], C[:, 3] = Vv[:, 0], Vv[:, 1]
    ss = SS(base.A, base.B, C)
    Q = ss.C @ ss.B + (ss.C @ ss.B).T
    np.testing.assert_allclose(np.linalg.eigvalsh(Q), [-0.0706, 0.0706], rtol=1e-12)
    d = 3e-3
    nd = d * np.sqrt(ss.C.size)  # ||dC||_F = ||dB||_F for this box (both 2 x 4)
    bound = 2 * (nd * np.linalg.norm(ss.B) + np.linalg.norm(ss.C) * nd + nd * nd)
    assert bound < 0.0706
    r = certify(P(ss, precision=_box(ss, d)))
    assert r.verdict == "not_ni", r.summary
    assert "C'B' + B'^T C'^T >= 0 fails in the whole box" in r.summary


def test_close_modes_strictly_ni():
    """Two equal masses (k = 1e4) coupled by a weak spring kc = 50: modes at 100 and 100.5 rad/s with
    shapes [1, 1] and [1, -1] (orthogonal), proportional damping C_d = 2e-7 K (zeta ~ 1e-5); force in,
    position out. Each mode's term of j(G - G*) is phi phi^T 2 zeta_i w_i w / |w_i^2 - w^2 + 2 j zeta_i w_i w|^2
    > 0 and the shapes span R^2, so j(G - G*) > 0 for every w > 0: strictly NI. Between the modes
    lambda_min / ||G|| falls to ~1e-5, far above round-off (1e-16 relative)."""
    k, kc, alpha = 1e4, 50.0, 2e-7
    K = np.array([[k + kc, -kc], [-kc, k + kc]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-K, -alpha * K]])
    ss = SS(A, np.vstack([np.zeros((2, 2)), np.eye(2)]), np.hstack([np.eye(2), np.zeros((2, 2))]))
    # oracle: the modal closed form, min of lambda_min / ||G|| between the modes
    w1, w2 = np.sqrt(k), np.sqrt(k + 2 * kc)
    shapes = np.array([[1.0, 1.0], [1.0, -1.0]]) / np.sqrt(2)
    ratios = []
    for w in np.linspace(w1, w2, 2001):
        G = sum(np.outer(shapes[i], shapes[i]) / (wi ** 2 - w ** 2 + 1j * alpha * wi ** 2 * w)
                for i, wi in enumerate((w1, w2)))
        H = 1j * (G - G.conj().T)
        ratios.append(np.linalg.eigvalsh(0.5 * (H + H.conj().T))[0] / np.linalg.norm(G, 2))
        Gs = ss.C @ np.linalg.solve(1j * w * np.eye(4) - ss.A, ss.B)
        np.testing.assert_allclose(Gs, G, rtol=1e-9, atol=1e-12 * np.linalg.norm(G))
    assert 1e-7 < min(ratios) < 1e-4
    r = certify(P(ss, "close_modes"))
    assert r.verdict == "strictly_ni", r.summary


def _printed(M: np.ndarray, sig: int) -> tuple[np.ndarray, np.ndarray]:
    """M printed to ``sig`` significant digits, and half a unit in the last printed digit (`auto`)."""
    out = np.array([float(f"{x:.{sig}g}") for x in M.ravel()]).reshape(M.shape)
    half = np.array([0.5 * 10.0 ** (np.floor(np.log10(abs(x))) - (sig - 1)) if x != 0 else 0.0
                     for x in M.ravel()]).reshape(M.shape)
    return out, half


@pytest.mark.parametrize("seed", [1, 3], ids=["narrow-bands", "wide-band"])
def test_printed_similarity_of_an_ni_plant_is_ni_within_precision(seed):
    """A collocated 2x2 modal plant (modes 10 and 60 rad/s) through a random similarity, printed to 4
    digits with `precision: auto`. Truth: the unrounded plant is NI (collocated, damped modes) and lies
    in the box by construction, so `ni_within_precision` is right; the printed one is not NI (seed 1:
    bands at both ends, seed 3: one band from DC to ~1e3 rad/s). Reaching it needs A moved too. The
    nearby plant is checked here: inside the box, and lambda_min >= 0 on a dense grid."""
    from higs_cli.plant import Precision
    from tests.ni.test_adversarial import dense_sweep

    base = modal_plant([10.0, 60.0], [0.02, 0.01], np.array([[1.0, 0.4], [0.2, 1.0]]))
    T = np.random.default_rng(seed).normal(size=(4, 4)) + 2 * np.eye(4)
    Ti = np.linalg.inv(T)
    exact = (Ti @ base.A @ T, Ti @ base.B, base.C @ T)
    (A, dA), (B, dB), (C, dC) = (_printed(M, 4) for M in exact)
    for M, P0, d in zip((A, B, C), exact, (dA, dB, dC)):
        assert np.all(np.abs(M - P0) <= d)  # the unrounded plant is inside the box
    ss = SS(A, B, C)
    w, lam = dense_sweep(ss, per_decade=20)
    assert lam.min() < 0  # the printed plant is not NI
    r = certify(P(ss, precision=Precision(dA, dB, dC, np.zeros((2, 2)), "auto")))
    assert r.verdict == "ni_within_precision", r.summary
    assert "moving A, B, C by at most" in r.summary  # B and C alone do not reach it
    near = r.nearby
    for M, N, d in ((A, near.A, dA), (B, near.B, dB), (C, near.C, dC)):
        assert np.all(np.abs(N - M) <= d * (1 + 1e-9))
    w, lam = dense_sweep(near, per_decade=20)
    assert lam.min() >= -1e-12 * np.max(np.abs(lam))
