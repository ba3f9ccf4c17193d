"""Verdicts known from physics: never misclassified, above all no non-NI plant called NI."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from higs_cli.errors import InputError
from higs_cli.lti.models import mass_spring_chain, modal_plant, random_collocated_modal
from higs_cli.ni import certify
from higs_cli.plant import Plant, StateSpace

NI_OK = ("strictly_ni", "ni")


def P(ss: StateSpace, name: str = "t") -> Plant:
    return Plant(name=name, ss=ss, source_file=f"{name}.yaml")


def beam(n_modes: int, x_act, zeta: float, c: float = 100.0, output: str = "position") -> StateSpace:
    """Pinned-pinned beam: omega_i = c (i pi)^2, mode shapes sin(i pi x) at the actuator points."""
    i = np.arange(1, n_modes + 1)
    omega = c * (i * np.pi) ** 2
    phi = np.array([np.sin(i * np.pi * x) for x in x_act])
    return modal_plant(omega, np.full(n_modes, zeta), phi, output=output)


def test_collocated_chain_damped_is_strictly_ni():
    ss = mass_spring_chain([1.0, 2.0, 0.5], [100.0, 50.0, 80.0], [0.5, 0.2, 0.3], force_at=[0, 2])
    r = certify(P(ss))
    assert r.verdict == "strictly_ni"
    assert r.certificate is not None and r.certificate.verified
    assert not r.violation_bands


def test_collocated_chain_undamped_is_ni_not_strict():
    ss = mass_spring_chain([1.0, 2.0, 0.5], [100.0, 50.0, 80.0], [0.0, 0.0, 0.0], force_at=[1])
    r = certify(P(ss))
    assert r.verdict == "ni"
    assert "imaginary axis" in r.summary


def test_modal_beam_damped_strictly_ni_and_undamped_ni():
    assert certify(P(beam(5, [0.3, 0.71], 0.01))).verdict == "strictly_ni"
    assert certify(P(beam(5, [0.3, 0.71], 0.0))).verdict == "ni"


def test_undamped_oscillator_ni_not_strict():
    r = certify(P(modal_plant([50.0], [0.0], np.array([[2.0]]))))
    assert r.verdict == "ni"
    assert r.check("strictly NI (A Hurwitz, j(G - G*) > 0 on (0, inf))").passed is False


@pytest.mark.parametrize("case", ["velocity", "noncollocated", "sign_flip", "skew_D", "unstable"])
def test_not_ni_cases(case):
    if case == "velocity":
        ss = beam(3, [0.3], 0.02, output="velocity")
    elif case == "noncollocated":
        ss = mass_spring_chain([1.0, 1.0, 1.0], [100.0, 100.0, 100.0], [0.3, 0.3, 0.3], force_at=[0], measure_at=[2])
    elif case == "sign_flip":
        b = beam(3, [0.3, 0.6], 0.02)
        ss = StateSpace(b.A, b.B, -b.C, b.D)
    elif case == "skew_D":
        b = beam(3, [0.3, 0.6], 0.02)
        ss = StateSpace(b.A, b.B, b.C, np.array([[0.0, 1e-3], [-1e-3, 0.0]]))
    else:
        b = modal_plant([10.0, 40.0], [0.05, 0.02], np.array([[1.0, 0.5]]))
        A = b.A.copy()
        A[1, 1] = +0.5  # negative damping on the first mode
        ss = StateSpace(A, b.B, b.C, b.D)
    r = certify(P(ss))
    assert r.verdict == "not_ni", r.summary
    assert r.certificate is None or not r.certificate.verified
    if case == "skew_D":
        assert not r.check("D = D^T").passed
    if case == "unstable":
        assert not r.check("stable").passed


def test_wrong_sign_high_frequency_mode_located():
    omega = [10.0, 80.0, 600.0, 5000.0]
    phi = np.array([[1.0, 0.8, 0.6, 0.3]])
    phi_out = phi.copy()
    phi_out[0, -1] *= -1  # the 5000 rad/s mode has the wrong sign
    ss = modal_plant(omega, [0.02] * 4, phi, phi_out)
    r = certify(P(ss))
    assert r.verdict == "not_ni"
    near = [b for b in r.violation_bands if b.lo_rad_s <= 5000.0 * 1.5 and (b.hi_rad_s is None or b.hi_rad_s >= 5000.0 / 1.5)]
    assert near, r.violation_bands
    assert any("5000" in b.cause for b in near)
    # the band holds the mode: Im G changes sign around it (independent: a direct evaluation at 5000 rad/s)
    from higs_cli.lti import freqresp

    assert freqresp(ss, np.array([5000.0]))[0, 0, 0].imag > 0  # j(G - G*) = -2 Im G < 0 there


def test_free_mass_poles_at_origin_generalized():
    ss = mass_spring_chain([1.0, 1.0], [0.0, 40.0], [0.0, 0.4], force_at=[0, 1], grounded=True)
    r = certify(P(ss))
    assert r.verdict == "ni"
    assert not r.check("det A != 0").passed
    assert any("det A" in n for n in r.notes)


def test_non_square_is_input_error():
    ss = modal_plant([10.0, 30.0], [0.01, 0.01], np.array([[1.0, 0.5], [0.2, 1.0]]), np.array([[1.0, 0.5]]))
    with pytest.raises(InputError) as exc:
        certify(P(ss, "ns"))
    assert "NI needs a square plant" in str(exc.value)
    assert "state_space.B/C" in str(exc.value) and "ns.yaml" in str(exc.value)


@settings(max_examples=15, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), ports=st.integers(1, 3), modes=st.integers(1, 6), undamped=st.booleans())
def test_random_collocated_never_not_ni(seed, ports, modes, undamped):
    rng = np.random.default_rng(seed)
    ss = random_collocated_modal(rng, modes, ports, omega_range=(10.0, 1e4), zeta_range=(1e-3, 0.1), undamped=undamped)
    r = certify(P(ss))
    assert r.verdict in NI_OK, r.summary
    if undamped:
        assert r.verdict == "ni"
    elif modes >= ports:
        # j(G - G*) = sum_i phi_i phi_i^T c_i(w), c_i > 0: positive definite when phi has full row rank
        assert r.verdict == "strictly_ni", r.summary
    # physics identity for NI plants: G(0) - D = C Y C^T
    if r.certificate is not None and r.certificate.verified and r.certificate.form == "xiong":
        Y = r.certificate.Y
        np.testing.assert_allclose(ss.C @ Y @ ss.C.T, r.dc_gain, rtol=1e-3, atol=1e-3 * np.abs(r.dc_gain).max())


@settings(max_examples=25, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), ports=st.integers(1, 3), modes=st.integers(1, 6),
       kind=st.sampled_from(["flip", "velocity", "flip_one"]), undamped=st.booleans())
def test_random_broken_never_ni(seed, ports, modes, kind, undamped):
    """Lossless plants too: there j(G - G*) = 0 between the poles and only the residues show the sign."""
    rng = np.random.default_rng(seed)
    ss = random_collocated_modal(rng, modes, ports, omega_range=(10.0, 1e4), zeta_range=(1e-3, 0.1),
                                 undamped=undamped)
    if kind == "flip":
        ss = StateSpace(ss.A, ss.B, -ss.C, ss.D)
    elif kind == "velocity":
        ss = StateSpace(ss.A, ss.B, ss.C @ ss.A, ss.D)  # output s G(s) minus CB = 0: velocity
    else:
        # flip the output of the mode with the largest own peak |phi|^2 / (zeta w^2). A small flipped
        # mode can be outweighed by its neighbours (then the plant IS NI), so the oracle is an
        # independent modal sum of j(G - G*) at that mode's frequency; lossless modes always show
        # the wrong sign in their residue.
        om = np.sqrt(-np.diag(ss.A, -1)[::2])
        ze = -np.diag(ss.A)[1::2] / (2 * om)
        phi = ss.C[:, ::2]
        k = int(np.argmax(np.sum(phi ** 2, axis=0) / (np.maximum(ze, 1e-12) * om ** 2)))
        C = ss.C.copy()
        C[:, 2 * k] *= -1
        ss = StateSpace(ss.A, ss.B, C, ss.D)
        if not undamped:
            w = om[k]
            sgn = np.ones(om.size)
            sgn[k] = -1
            G = sum(sgn[i] * np.outer(phi[:, i], phi[:, i]) / (om[i] ** 2 - w ** 2 + 2j * ze[i] * om[i] * w)
                    for i in range(om.size))
            lam = np.linalg.eigvalsh(1j * (G - G.conj().T))
            assume(lam[0] < -1e-8 * np.abs(lam).max())
    r = certify(P(ss))
    assert r.verdict == "not_ni", r.summary


def test_non_minimal_realizations():
    """A hidden stable mode leaves G NI (LMI not attempted, minimality reported); a hidden unstable
    mode makes the plant internally unstable: not NI."""
    b = mass_spring_chain([1.0, 2.0], [100.0, 50.0], [0.5, 0.2], force_at=[0])
    n = b.n_states
    for pole, expect in ((-3.0, NI_OK), (+3.0, ("not_ni",))):
        A = np.zeros((n + 1, n + 1))
        A[:n, :n] = b.A
        A[n, n] = pole
        B = np.vstack([b.B, np.zeros((1, 1))])  # uncontrollable extra state
        C = np.hstack([b.C, np.ones((1, 1))])
        r = certify(P(StateSpace(A, B, C, b.D)))
        assert r.verdict in expect, r.summary
        assert not r.check("minimal").passed


def test_sign_flipped_mems_is_not_explained_by_precision(mems_plant):
    """-G of the MEMS plant is far from NI: the precision box must not rescue it."""
    ss = mems_plant.ss
    flipped = dataclasses.replace(mems_plant, ss=StateSpace(ss.A, ss.B, -ss.C, ss.D))
    r = certify(flipped)
    assert r.verdict == "not_ni"
    assert r.nearby is None
    assert not r.check("NI plant within the precision box").passed


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_double_pole_at_origin_sign(sign):
    """G = sign / s^2: j(G - G*) = 0 on the whole axis, only lim s^2 G(s) = sign shows NI-ness."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    ss = StateSpace(A, np.array([[0.0], [1.0]]), sign * np.array([[1.0, 0.0]]), np.zeros((1, 1)))
    r = certify(P(ss))
    assert r.verdict == ("ni" if sign > 0 else "not_ni"), r.summary
    assert r.check("origin: lim s^2 G(s) >= 0").passed == (sign > 0)
