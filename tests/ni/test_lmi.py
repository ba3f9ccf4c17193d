"""NI-lemma certificates: residuals recomputed here from Y, and NI identities they must satisfy."""

from __future__ import annotations

import numpy as np

from higs_cli.lti.models import mass_spring_chain, random_collocated_modal
from higs_cli.ni import certify
from higs_cli.plant import Plant


def _check_xiong(ss, cert):
    A, B, C = ss.A, ss.B, ss.C
    Y = cert.Y
    assert np.allclose(Y, Y.T)
    ey = np.linalg.eigvalsh(Y)
    assert ey[0] > 0
    L = A @ Y + Y @ A.T
    assert np.linalg.eigvalsh(L)[-1] <= 1e-6 * np.linalg.norm(A, 2) * np.linalg.norm(Y, 2)
    rel = np.linalg.norm(B + A @ Y @ C.T) / np.linalg.norm(B)
    assert rel <= 1e-4
    assert abs(rel - cert.rel_residual) <= 1e-12 + 1e-6 * rel  # reported residual is the real one
    return Y


def test_chain_certificate_and_dc_identity():
    ss = mass_spring_chain([1.0, 2.0, 0.5], [100.0, 50.0, 80.0], [0.5, 0.2, 0.3], force_at=[0, 2])
    r = certify(Plant(name="chain", ss=ss))
    assert r.certificate.form == "xiong" and r.certificate.verified
    Y = _check_xiong(ss, r.certificate)
    # NI lemma: G(0) - D = C Y C^T (G(0) from a direct solve)
    G0 = -ss.C @ np.linalg.solve(ss.A, ss.B)
    np.testing.assert_allclose(ss.C @ Y @ ss.C.T, G0, rtol=1e-3)


def test_wide_band_40_states_certificate():
    """20 modes over 3 decades, 4 ports: the scaled LMI must still give a verified certificate."""
    ss = random_collocated_modal(np.random.default_rng(7), 20, 4, omega_range=(10.0, 1e4), zeta_range=(1e-3, 0.1))
    r = certify(Plant(name="wide", ss=ss))
    assert r.verdict == "strictly_ni"
    assert r.certificate is not None and r.certificate.verified
    _check_xiong(ss, r.certificate)


def test_origin_poles_certificate_is_checked_not_trusted():
    """Free mass + spring: the PR LMI in P has no interior (P = diag(0, ...) is singular, a rigid-body
    mode stores no potential energy). Whatever the solver returns, the reported residuals are the
    real ones and the verdict rests on the exact frequency test."""
    ss = mass_spring_chain([1.0, 1.0], [0.0, 40.0], [0.0, 0.4], force_at=[0, 1])
    r = certify(Plant(name="free", ss=ss))
    assert r.verdict == "ni"
    c = r.certificate
    assert c is not None and c.form == "generalized"
    if c.verified:
        P = c.Y
        A, B, C = ss.A, ss.B, ss.C
        K = np.block([[P @ A + A.T @ P, P @ B - A.T @ C.T], [B.T @ P - C @ A, -(C @ B + B.T @ C.T)]])
        assert np.linalg.eigvalsh(P)[0] >= -1e-9 * np.linalg.norm(P, 2)
        assert np.linalg.eigvalsh(0.5 * (K + K.T))[-1] <= 1e-6 * np.linalg.norm(K, 2)
    else:
        assert "frequency test" in r.summary
