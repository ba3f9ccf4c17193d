"""Issue 9: plants that are NOT negative imaginary but that certify once called NI.

Each plant is built so that its truth is known from the construction and is shown here without
``higs_cli.ni``: residue matrices and Jordan structure read off the modal realization and evaluated
in 50-digit arithmetic, closed forms, and lambda_min(j(G - G^*)) at 50 digits. Each must get
``not_ni`` or ``undecided`` (with a failed check or a stated reason), never ``ni``/``strictly_ni``.
"""

from __future__ import annotations

import subprocess
import sys

import mpmath as mp
import numpy as np
import pytest

from higs_cli.errors import InputError
from higs_cli.lti.models import modal_plant
from higs_cli.ni import certify
from tests.ni.physics_plants import (
    NI_OK,
    SS,
    P,
    append_hidden_mode,
    assert_edge,
    bisect_sign_change,
    check_named,
    edge_uncertainty,
    hermitian_eigs_mp,
    lam_min_mp,
    rigid_modal,
    rotate,
    roundoff_bound,
)

NOT_NI = ("not_ni", "undecided")
DELTAS = [2.0 ** -20, 2.0 ** -30]  # powers of two: products with them are exact, the truth is exact


def assert_refused(r):
    """not_ni, or undecided with its reason; never an NI verdict."""
    assert r.verdict in NOT_NI, r.summary
    if r.verdict == "undecided":
        assert r.summary.strip() and any(not c.passed for c in r.checks), r.summary


def rot2(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def blind_frequency_test(ss, ws) -> None:
    """The trap: j(G - G^*) >= 0 at every test frequency (50 digits), so only the pole structure decides."""
    for w in ws:
        assert lam_min_mp(ss, w) > -1e-40


# ------------------------------------------------------------------ rigid-body pair, R0 with a tiny negative eigenvalue
def rigid_pair(delta: float):
    """R0 / s^2 + two damped collocated modes, R0 = Q diag(1, -delta) Q^T (2x2), realized mode by
    mode: rigid mode i has input Q[:, i] and output d_i Q[:, i]. With delta a power of two the stored
    R0 = sum_i (d_i q_i) q_i^T is exactly symmetric, so j(G - G^*) gets nothing from it on the axis."""
    Q = rot2(0.3)
    fout = Q * np.array([1.0, -delta])[None, :]
    return rigid_modal((Q, fout), [5.0, 20.0], [0.02, 0.02], np.array([[1.0, 0.4], [0.3, 1.0]])), Q, fout


@pytest.mark.parametrize("rotated", [False, True])
@pytest.mark.parametrize("delta", DELTAS)
def test_rigid_pair_with_negative_origin_residue(delta, rotated):
    ss, Q, fout = rigid_pair(delta)
    r0 = fout @ Q.T  # lim s^2 G(s), read off the construction
    ev = hermitian_eigs_mp(r0)
    assert ev[0] < 0 and abs(ev[0] + delta) < 1e-14  # eigenvalue -delta (50 digits; Q orthogonal to 1e-16)
    np.testing.assert_array_equal(r0, r0.T)
    blind_frequency_test(ss, [0.01, 1.0, 5.0, 20.0, 1e3])
    if rotated:
        ss = rotate(ss, np.random.default_rng(7))
    assert_refused(certify(P(ss, "rigid_pair")))


# ------------------------------------------------------------------ Jordan block on the imaginary axis
def jordan_lossless(eps: float, w0: float = 10.0):
    """Two identical lossless oscillators, the second driving the first through eps:
    A = [[W, eps I], [0, W]], W = [[0, 1], [-w0^2, 0]], B = e4, C = [1 0 1 0] (+ a damped mode).
    G = 1/(s^2 + w0^2) + eps 2s / (s^2 + w0^2)^2 + 1/(s^2 + 2 s + 400): a double pole at j w0."""
    W = np.array([[0.0, 1.0], [-w0 * w0, 0.0]])
    A = np.zeros((6, 6))
    A[:2, :2] = A[2:4, 2:4] = W
    A[:2, 2:4] = eps * np.eye(2)
    A[4:, 4:] = [[0.0, 1.0], [-400.0, -2.0]]
    B = np.array([[0.0], [0.0], [0.0], [1.0], [0.0], [1.0]])
    C = np.array([[1.0, 0.0, 1.0, 0.0, 1.0, 0.0]])
    return SS(A, B, C)


@pytest.mark.parametrize("eps", [-1e-2, -1e-6])
def test_jordan_block_on_the_axis(eps):
    ss = jordan_lossless(eps)
    # truth 1 (closed form): -2 Im G(jw) = -2 eps 2w / (w0^2 - w^2)^2 + (damped mode) > 0 for eps < 0
    for w in (1.0, 9.9, 10.1, 30.0):
        s = 1j * w
        g = 1 / (s * s + 100) + eps * 2 * s / (s * s + 100) ** 2 + 1 / (s * s + 2 * s + 400)
        assert abs(lam_min_mp(ss, w) + 2 * g.imag) <= 1e-12 * abs(g)
    blind_frequency_test(ss, [1.0, 9.9, 10.1, 30.0])
    # truth 2 (Jordan structure, 50 digits): nullity of (A - j w0 I) is 1, of its square 2
    with mp.workdps(50):
        M = mp.matrix(ss.A.tolist()) - mp.mpc(0, mp.sqrt(mp.mpf(100))) * mp.eye(6)
        s1 = mp.svd_c(M, compute_uv=False)
        s2 = mp.svd_c(M * M, compute_uv=False)
        small = lambda sv: sum(1 for x in sv if abs(x) < mp.mpf(10) ** -30)
        assert small(s1) == 1 and small(s2) == 2
    r = certify(P(ss, "jordan"))
    assert_refused(r)


# ------------------------------------------------------------------ repeated lossless modes, combined residue wrong-signed
def repeated_lossless(delta: float, w0: float = 10.0):
    """K / (s^2 + w0^2) with K = Q diag(1, -delta) Q^T from two modes at exactly w0, plus a damped
    collocated mode: j Res_{j w0} G = K / (2 w0) has the eigenvalue -delta / (2 w0) < 0."""
    Q = rot2(0.7)
    fout = Q * np.array([1.0, -delta])[None, :]
    lossless = modal_plant([w0, w0], [0.0, 0.0], Q, fout)
    damped = modal_plant([50.0], [0.02], np.array([[1.0], [0.5]]))
    A = np.block([[lossless.A, np.zeros((4, 2))], [np.zeros((2, 4)), damped.A]])
    return SS(A, np.vstack([lossless.B, damped.B]), np.hstack([lossless.C, damped.C])), Q, fout


@pytest.mark.parametrize("rotated", [False, True])
@pytest.mark.parametrize("delta", DELTAS)
def test_repeated_lossless_modes_with_wrong_sign_component(delta, rotated):
    ss, Q, fout = repeated_lossless(delta)
    K = fout @ Q.T
    ev = hermitian_eigs_mp(K / 20.0)  # j * residue at j w0 = K / (2 w0), both modes semisimple (modal form)
    assert ev[0] < 0 and abs(ev[0] * 20.0 + delta) < 1e-14
    blind_frequency_test(ss, [1.0, 9.0, 11.0, 50.0])
    if rotated:
        ss = rotate(ss, np.random.default_rng(11))
    assert_refused(certify(P(ss, "repeated_lossless")))


# ------------------------------------------------------------------ bands the scan must not miss
def crosstalk_plant(eps: float = 1e-6):
    """2x2 collocated modes at 1e3 and 3e3 rad/s (zeta 1e-4) plus a cross-talk eps from mode 2 into
    output 1: G(0) gets the skew part eps / (2 w2^2), so j(G - G^*) is indefinite from DC up to the
    frequency where the collocated -2 Im G ~ w overtakes it, far below the modes."""
    phi = np.array([[1.0, 0.5], [0.3, 1.0]])
    ss = modal_plant([1e3, 3e3], [1e-4, 1e-4], phi)
    C = ss.C.copy()
    C[0, 2] += eps  # position of mode 2 seen by sensor 1
    return SS(ss.A, ss.B, C)


def test_crosstalk_band_from_dc_is_found():
    """Two bands, both decided by the data: [0, w_c) from the skew G(0) and (w_h, inf) where the skew
    1/w^2 term (CAB - (CAB)^T ~ eps) overtakes the collocated 1/w^3 term."""
    ss = crosstalk_plant()
    f = lambda w: lam_min_mp(ss, w)
    assert f(1e-3) < 0 and f(100.0) > 0 and f(1e7) < 0  # truth at 50 digits
    w_c = bisect_sign_change(f, 1e-3, 100.0)
    w_h = bisect_sign_change(f, 1e4, 1e7)
    gnorm = np.linalg.norm(ss.C @ np.linalg.solve(-ss.A, ss.B), 2)
    assert f(1e-3) / gnorm < -1e-8  # the size the issue describes: lambda / ||G|| ~ -1e-7
    for w in (w_c / 2, 100.0, 2 * w_h):  # each sign far above round-off (> 1e3 x the bound)
        assert abs(f(w)) > 1e3 * roundoff_bound(ss, w)
    r = certify(P(ss, "crosstalk"))
    assert r.verdict not in ("strictly_ni", "ni"), r.summary
    assert_refused(r)
    assert_two_bands(r, ss, w_c, w_h)


def assert_two_bands(r, ss, w_lo: float, w_hi: float) -> None:
    """Exactly the bands [0, w_lo) and (w_hi, inf): one from DC, one to infinity, nothing merged."""
    bands = r.violation_bands
    assert len(bands) == 2, bands
    low = [b for b in bands if b.lo_rad_s == 0.0]
    assert len(low) == 1, bands
    (high,) = [b for b in bands if b is not low[0]]
    assert high.hi_rad_s is None and high.lo_rad_s != 0.0, bands
    assert_edge(low[0], "hi", w_lo, edge_uncertainty(ss, w_lo))
    assert_edge(high, "lo", w_hi, edge_uncertainty(ss, w_hi))


def skewed_D_plant(skew: float = 2.0 ** -40):
    """Collocated 2x2 modes at 10 and 40 rad/s (zeta 0.01) with D = [[1, 0.5 + k], [0.5 - k, 2]]:
    j(D - D^T) has eigenvalues +-2k at every frequency, so j(G - G^*) < 0 near DC (where the dynamic
    part ~ w) and at high frequency (where it ~ 1/w^3): two bands [0, w_lo) and (w_hi, inf)."""
    ss = modal_plant([10.0, 40.0], [0.01, 0.01], np.array([[1.0, 0.5], [0.2, 1.0]]))
    D = np.array([[1.0, 0.5 + skew], [0.5 - skew, 2.0]])  # exact: 0.5 +- 2^-40 is representable
    return SS(ss.A, ss.B, ss.C, D)


def test_skew_D_1e12_has_both_bands():
    ss = skewed_D_plant()
    f = lambda w: lam_min_mp(ss, w)
    w_lo = bisect_sign_change(f, 1e-12, 1.0)
    w_hi = bisect_sign_change(f, 100.0, 1e7)
    assert f(w_lo / 10) < 0 and f(w_hi * 10) < 0
    for w in (1e-5, np.sqrt(w_lo * w_hi), 1e3):  # NI in between, far above round-off: two bands, not one
        assert f(w) > 1e3 * roundoff_bound(ss, w)
    r = certify(P(ss, "skew_D"))
    assert_refused(r)
    assert_two_bands(r, ss, w_lo, w_hi)  # here |D| dominates the round-off: the edges are known to ~1e-2
    d = r.to_dict()["violation_bands"]
    assert all("edge_limited_by_roundoff" in x for x in d)


# ------------------------------------------------------------------ hidden modes in rotated coordinates
@pytest.mark.parametrize("kind", ["uncontrollable", "unobservable"])
@pytest.mark.parametrize("w_hidden,zeta", [(30.0, 0.05), (10.0, 0.02), (30.0, -0.05)])
def test_rotated_realization_with_hidden_mode_is_not_minimal(kind, w_hidden, zeta):
    """G(s) of the visible part is a collocated modal plant; the appended mode is invisible by
    construction (zero B rows or zero C columns in the block-diagonal coordinates). (10, 0.02)
    duplicates a visible pole exactly; zeta < 0 is an unstable hidden mode (never NI: the realization
    is not internally stable)."""
    base = modal_plant([10.0, 100.0], [0.02, 0.01], np.array([[1.0, 0.5]]))
    hid = append_hidden_mode(base, w_hidden, zeta, kind)
    for w in (1.0, 10.0 * (1 + 1e-3), 300.0):  # G(s) unchanged (50 digits)
        assert abs(lam_min_mp(hid, w) - lam_min_mp(base, w)) <= 1e-30 + 1e-40 * abs(lam_min_mp(base, w))
    ss = rotate(hid, np.random.default_rng(13))
    # truth after rotation: PBH at the hidden pole still rank-deficient to round-off (relative 1e-12)
    lam = np.linalg.eigvals(ss.A)
    l0 = lam[np.argmin(np.abs(lam - complex(-zeta * w_hidden, w_hidden * np.sqrt(1 - zeta ** 2))))]
    X = l0 * np.eye(ss.n_states) - ss.A
    pbh = np.hstack([X, ss.B]) if kind == "uncontrollable" else np.vstack([X, ss.C])
    assert np.linalg.svd(pbh, compute_uv=False)[-1] < 1e-12 * np.linalg.norm(ss.A, 2)
    r = certify(P(ss, "hidden"))
    assert not check_named(r, "minimal").passed, r.summary
    if zeta < 0:
        assert r.verdict not in NI_OK, r.summary


# ------------------------------------------------------------------ files and commands
def _frd_yaml(tmp_path, header: str, unit_line: str, omega):
    G = 1.0 / (100.0 - omega ** 2 + 2j * 0.05 * 10 * omega)  # collocated mode, closed form
    rows = "\n".join(f"{w:.17g},{g.real:.17g},{g.imag:.17g}" for w, g in zip(omega, G))
    (tmp_path / "d.csv").write_text(f"{header},G11_re,G11_im\n{rows}\n")
    f = tmp_path / "p.yaml"
    f.write_text(f"name: frd_units\nfrd:\n  file: d.csv\n{unit_line}")
    return f


@pytest.mark.parametrize("unit_line", ["", "  frequency_unit: Hz\n", "  frequency_unit: rad/s\n"])
def test_frd_header_in_rad_s_is_not_read_as_hz(tmp_path, unit_line):
    from higs_cli.io.files import load_plant

    omega = np.logspace(0, 2, 50)
    f = _frd_yaml(tmp_path, "frequency_rad_s", unit_line, omega)
    try:
        pl = load_plant(f)
    except InputError as e:  # a conflict between the header and frequency_unit is bad input
        assert "Hz" in unit_line and "frequency" in str(e)
        return
    np.testing.assert_allclose(pl.frd.omega_rad_s, omega, rtol=1e-15)


def test_frd_header_in_hz_is_not_read_as_rad_s(tmp_path):
    from higs_cli.io.files import load_plant

    f_hz = np.logspace(0, 2, 50)
    f = _frd_yaml(tmp_path, "frequency_hz", "  frequency_unit: rad/s\n", f_hz)
    try:
        pl = load_plant(f)
    except InputError as e:
        assert "frequency" in str(e)
        return
    np.testing.assert_allclose(pl.frd.omega_rad_s, 2 * np.pi * f_hz, rtol=1e-15)


@pytest.mark.parametrize("w2", ["1.0", "1000000.0"])
def test_design_on_a_lossless_oscillator_does_not_crash(tmp_path, w2):
    """1/(s^2 + w0^2) is NI (textbook); design must answer (exit 0 or 1), never a traceback or exit 2."""
    f = tmp_path / "osc.yaml"
    f.write_text(f"name: osc\nstate_space:\n  A: [[0.0, 1.0], [-{w2}, 0.0]]\n  B: [[0.0], [1.0]]\n  C: [[1.0, 0.0]]\n")
    p = subprocess.run([sys.executable, "-m", "higs_cli", "design", str(f), "-q"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=600)
    assert "Traceback" not in p.stderr and p.returncode in (0, 1), p.stderr[-2000:]


def test_design_on_an_ni_plant_with_symmetric_D_is_not_bad_input(tmp_path):
    """G = 1/(s^2 + 2s + 100) + 0.01: strictly NI (damped collocated mode plus a symmetric D)."""
    f = tmp_path / "d.yaml"
    f.write_text("name: with_d\nstate_space:\n  A: [[0.0, 1.0], [-100.0, -2.0]]\n  B: [[0.0], [1.0]]\n"
                 "  C: [[1.0, 0.0]]\n  D: [[0.01]]\n")
    p = subprocess.run([sys.executable, "-m", "higs_cli", "design", str(f), "-q"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=600)
    assert "Traceback" not in p.stderr and p.returncode in (0, 1), p.stderr[-2000:]


# ------------------------------------------------------------------ precision: auto, the box holds an NI plant
def _printed(x: float, decimals: int) -> str:
    return f"{x:.10f}" if float(x).is_integer() or decimals > 2 else f"{x:.{decimals}f}"


def test_precision_auto_box_containing_an_ni_plant_is_not_not_ni(tmp_path):
    """A 3-mass chain (m = 1, 3, 0.7 kg), forces and positions at masses 1 and 3: NI by physics.
    Printed with 2 decimals in the dynamic entries of A (the rest with 10), so the printed matrices
    are not NI (M^-1 K rounded is no longer M^-1 times a symmetric matrix), while the exact plant
    lies inside the half-unit box by construction. The search may fail to find it; then the answer
    is undecided, not not_ni."""
    from higs_cli.io.files import load_plant
    from higs_cli.lti.models import mass_spring_chain

    exact = mass_spring_chain([1.0, 3.0, 0.7], [1000.0, 700.0, 300.0], [0.3, 0.2, 0.1], [0, 2])
    rows = lambda M, dec: "\n".join("    - [" + ", ".join(_printed(x, dec) for x in row) + "]" for row in M)
    text = (f"name: chain3_printed\nprecision: auto\nstate_space:\n  A:\n{rows(exact.A, 2)}\n"
            f"  B:\n{rows(exact.B, 10)}\n  C:\n{rows(exact.C, 10)}\n")
    f = tmp_path / "printed.yaml"
    f.write_text(text)
    pl = load_plant(f)
    # truth: the exact NI plant is inside the box ...
    for M, M0, dM in ((pl.ss.A, exact.A, pl.precision.dA), (pl.ss.B, exact.B, pl.precision.dB),
                      (pl.ss.C, exact.C, pl.precision.dC)):
        assert np.all(np.abs(M - M0) <= dM)
    # ... and the printed plant itself is not NI: G(0) has a skew part far above round-off
    G0 = pl.ss.C @ np.linalg.solve(-pl.ss.A, pl.ss.B)
    assert np.abs(G0 - G0.T).max() > 1e-8 * np.abs(G0).max()
    assert min(lam_min_mp(pl.ss, w) for w in (1e-3, 1e-2)) < 0
    r = certify(pl)
    assert r.verdict != "not_ni", r.summary
