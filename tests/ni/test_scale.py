"""certify above the SDP size: explicit modal certificate (no SDP) or an explicitly named skip."""

from __future__ import annotations

import numpy as np
from scipy.linalg import block_diag

from higs_cli.lti.models import modal_plant, random_collocated_modal
from higs_cli.ni import certify
from higs_cli.ni.core import SDP_MAX_STATES
from higs_cli.plant import Plant, StateSpace


def test_120_states_strictly_ni_with_explicit_certificate():
    ss = random_collocated_modal(np.random.default_rng(7), 60, 4)
    assert ss.n_states == 120 > SDP_MAX_STATES
    r = certify(Plant(name="big", ss=ss))
    assert r.verdict == "strictly_ni"
    cert = r.certificate
    assert cert is not None and cert.verified
    assert "no SDP" in cert.solver_status
    lmi = [c for c in r.checks if c.name == "NI-lemma LMI"]
    assert len(lmi) == 1 and lmi[0].passed and "explicit block-diagonal construction" in lmi[0].detail
    # independent: for M q'' + D q' + K q = Phi u, y = Phi^T q with M = I the NI-lemma Y is
    # diag(K^-1, I) (B + A Y C^T = 0 and A Y + Y A^T = diag(0, -2D) by hand); here per mode
    w = np.sqrt(-ss.A[1::2, ::2].diagonal())  # A[2i+1, 2i] = -w_i^2 (modal_plant)
    Y_ref = block_diag(*[np.diag([1 / wk ** 2, 1.0]) for wk in w])
    assert np.linalg.norm(cert.Y - Y_ref) <= 1e-8 * np.linalg.norm(Y_ref)


def test_large_plant_without_certificate_names_its_evidence():
    # a rigid-body mode (double pole at 0, PSD residue) makes det A = 0: no explicit Xiong certificate,
    # and above SDP_MAX_STATES no SDP either; the verdict must say what it rests on and stay 'ni'
    rng = np.random.default_rng(3)
    omega = np.concatenate([[0.0], np.sort(10 ** rng.uniform(0, 3, 31))])
    zeta = np.concatenate([[0.0], np.full(31, 0.02)])
    ss = modal_plant(omega, zeta, rng.normal(size=(4, 32)))
    assert ss.n_states > SDP_MAX_STATES
    r = certify(Plant(name="rigid", ss=ss))
    assert r.verdict == "ni"
    assert r.certificate is None
    msg = f"lmi: skipped (n > {SDP_MAX_STATES}): verdict rests on the exact frequency test and the residue checks"
    assert msg in r.notes
    assert any(msg in c.detail for c in r.checks if c.name == "NI-lemma LMI")


def test_large_not_ni_plant_gets_no_certificate():
    rng = np.random.default_rng(5)
    ss = random_collocated_modal(rng, 40, 4)
    vel = StateSpace(ss.A, ss.B, ss.C @ ss.A, ss.C @ ss.B)  # s G(s): velocity output, not NI
    r = certify(Plant(name="vel", ss=vel))
    assert r.verdict == "not_ni" and r.certificate is None


def test_explicit_certificate_first_below_the_sdp_size_without_cvxpy():
    # 40 states: the explicit modal certificate is tried before the SDP, so certify never imports
    # cvxpy for a collocated modal plant; Y against the closed form diag(1/w_k^2, 1) per mode
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "from higs_cli.lti.models import random_collocated_modal\n"
        "from higs_cli.ni import certify\n"
        "from higs_cli.plant import Plant\n"
        "ss = random_collocated_modal(np.random.default_rng(4), 20, 4)\n"
        "r = certify(Plant(name='m40', ss=ss))\n"
        "w = np.sqrt(-ss.A[1::2, ::2].diagonal())\n"
        "Yr = np.diag(np.ravel([[1 / x ** 2, 1.0] for x in w]))\n"
        "c = r.certificate\n"
        "print(r.verdict, c.verified, 'no SDP' in c.solver_status, 'explicit modal construction, no SDP' in r.summary,\n"
        "      np.linalg.norm(c.Y - Yr) <= 1e-8 * np.linalg.norm(Yr), 'cvxpy' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=600)
    assert out.stdout.split() == ["strictly_ni", "True", "True", "True", "True", "False"]


def test_sdp_when_no_explicit_certificate_exists():
    # a non-proportionally damped chain: its NI-lemma Y (diag(K^-1, M^-1) in physical coordinates) is not
    # block diagonal in modal coordinates, so the per-mode construction fails and the SDP decides
    from higs_cli.lti.models import mass_spring_chain

    ss = mass_spring_chain([1.0, 2.0, 0.5], [100.0, 50.0, 80.0], [0.5, 0.2, 0.3], force_at=[0, 2])
    r = certify(Plant(name="chain", ss=ss))
    assert r.verdict == "strictly_ni"
    cert = r.certificate
    assert cert is not None and cert.verified and "no SDP" not in cert.solver_status
    assert "(SDP;" in r.summary
    Y = cert.Y  # independent check of the NI lemma
    assert np.linalg.eigvalsh(Y)[0] > 0
    assert np.linalg.norm(ss.B + ss.A @ Y @ ss.C.T) <= 1e-4 * np.linalg.norm(ss.B)
