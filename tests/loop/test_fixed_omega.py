"""The certificate for a given omega_h (continuous engine) against the event-exact hybrid simulation.

Independent references: the exact event-driven continuous engine (higs_cli.sim.continuous, which
knows nothing of the certificate), the gain-mode eigenvalues of A + B K C, and V = (x, u)' P (x, u)
evaluated along simulated runs with the published P (plant coordinates).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from higs_cli.cli.app import app
from higs_cli.controller import Controller
from higs_cli.io.files import load_plant
from higs_cli.loop import certify_loop
from higs_cli.loop.problem import loop_data
from higs_cli.sim.continuous import simulate_continuous
from higs_cli.sim.scenarios import Scenario

W_SLOW = 22.36069634  # rad/s, the slower mode of noncollocated_chain2


def _chain():
    p = load_plant("noncollocated_chain2")
    G0 = float(-(p.ss.C @ np.linalg.solve(p.ss.A, p.ss.B))[0, 0])
    return p, G0


def _growth(ss, ctrl, x0, duration):
    """|x| over the last tenth of the run / |x| over the first tenth (exact hybrid engine)."""
    tr = simulate_continuous(ss, ctrl, Scenario(kind="initial", duration_s=duration, x0=tuple(x0)))
    x = tr.x
    n = max(len(x) // 10, 1)
    return float(np.linalg.norm(x[-n:]) / np.linalg.norm(x[:n])), tr


def test_higs_specific_instability_is_never_certified():
    """k_h = 0.5 / G(0), omega_h = 300 x the slow mode: the gain-mode loop is stable (limit 2 x k_h),
    yet the hybrid loop grows in the exact simulation; neither certificate may certify it."""
    p, G0 = _chain()
    ss = p.ss
    k = 0.5 / G0
    w = 300 * W_SLOW
    assert np.max(np.linalg.eigvals(ss.A + k * ss.B @ ss.C).real) < 0  # gain mode alone is stable
    g, _tr = _growth(ss, Controller("higs", (k,), (w,)), (1.0, 0.5, 0.0, 0.0), 40 * 2 * np.pi / W_SLOW)
    assert g > 2.0  # unstable (HIGS-specific)
    res = certify_loop(p, Controller("higs", (k,), (w,)), engine="continuous", omega_h_range=([w], [w]))
    assert res.verdict != "certified"
    assert res.fixed_omega_h.verdict != "certified"
    assert 1.0 not in res.fixed_omega_h.scales_certified


@pytest.mark.parametrize("frac", [0.4, 0.7])
def test_neither_class_certifies_a_growing_loop(frac):
    """More HIGS-specific instabilities of noncollocated_chain2 (omega_h = 300 x the slow mode, gain-mode
    loop stable): the exact simulation grows, and neither the piecewise-quadratic nor the quartic class
    passes its re-check there."""
    from higs_cli.loop.fixed_omega import check_scale

    p, G0 = _chain()
    k, w = frac / G0, 300 * W_SLOW
    assert np.max(np.linalg.eigvals(p.ss.A + k * p.ss.B @ p.ss.C).real) < 0
    g, _tr = _growth(p.ss, Controller("higs", (k,), (w,)), (1.0, 0.5, 0.0, 0.0), 40 * 2 * np.pi / W_SLOW)
    assert g > 2.0
    assert check_scale(loop_data(p.ss), np.array([k]), [np.array([w])]).cls is None


def test_fixed_omega_certifies_beyond_the_omega_free_range_and_simulation_agrees():
    """k_h = 0.05 / G(0), omega_h at the slow mode: the omega_h-free certificate stops at 0.66 x k_h,
    the fixed-omega_h one certifies k_h itself; runs of the exact engine from several initial states
    decay, and V with the published P never increases along them beyond round-off."""
    p, G0 = _chain()
    ss = p.ss
    k, w = 0.05 / G0, W_SLOW
    ctrl = Controller("higs", (k,), (w,))
    res = certify_loop(p, ctrl, engine="continuous", omega_h_range=([w], [w]))
    assert res.verdict == "not_certified" and res.certified_gain_scale < 1.0
    fx = res.fixed_omega_h
    assert fx.verdict == "certified" and 1.0 in fx.scales_certified
    assert fx.plant_check.passed and fx.plant_check.decrease_max_eig < 0 < fx.plant_check.positivity_min_eig
    _assert_runs_decay(ss, ctrl, lambda x, u, gain: fx.lyapunov(ss, [w], x, u, gain),
                       lambda z: np.einsum("ki,ij,kj->k", np.abs(z), np.abs(fx.P), np.abs(z)))


def _assert_runs_decay(ss, ctrl, V_of, size_of, period=2 * np.pi / W_SLOW, periods=40, x0s=None):
    """Exact runs from several initial states, and after a short input pulse from rest, decay, and the
    published piecewise-quadratic V (its piece chosen here from the simulated mode and u / (k e)) never
    increases beyond round-off along them (after the pulse has ended)."""
    from higs_cli.sim.trajectory import MODE_GAIN

    n = ss.A.shape[0]
    rng = np.random.default_rng(3)
    if x0s is None:
        x0s = [(1.0, 0.5, 0.0, 0.0), (0.0, 0.0, 3.0, -2.0)]
    duration = periods * period
    width = period / 6  # one pulse, a sixth of the slow period, at t = 0 (then the loop runs free)
    runs = [Scenario(kind="initial", duration_s=duration, x0=tuple(x0)) for x0 in
            list(x0s) + [tuple(rng.normal(size=n)) for _ in range(3)]]
    runs += [Scenario(kind="pulse", duration_s=duration, amplitude=a, frequency_hz=0.5 / duration,
                      duty=width * 0.5 / duration) for a in (1.0, -0.3)]
    for sc in runs:
        tr = simulate_continuous(ss, ctrl, sc)
        free = tr.t >= (width if sc.kind == "pulse" else 0.0)
        x, t = tr.x[free], tr.t[free]
        q = max(len(x) // 10, 1)
        assert not tr.diverged and np.linalg.norm(x[-q:]) < 0.5 * np.linalg.norm(x[:q]), sc.kind
        z = np.hstack([x, tr.x_h[free]])
        V = V_of(x, tr.x_h[free], tr.mode[free] == MODE_GAIN)
        assert np.max(np.diff(V)) <= 1e-9 * np.max(size_of(z)), (sc.kind, t[np.argmax(np.diff(V))])
        assert V[-1] < V[0]


def _designed_case(p, k, w, base_hi):
    """(omega_h-free range, largest fixed-omega_h scale) of the designed controller (k, w), both certified."""
    res = certify_loop(p, Controller("higs", (k,), (w,)), engine="continuous", omega_h_range=([w], [w]))
    base = res.certified_gain_scale
    assert res.verdict == "certified" and 1.0 <= base < base_hi
    fx = res.fixed_omega_h
    assert fx.verdict == "certified"
    return base, fx.largest_certified_scale


def _assert_certified_scale_holds(p, k, w, top, cls=None, **runs):
    """The certificate at top x k (of class ``cls`` when given), rebuilt and re-checked in the plant's
    coordinates, and exact runs there (:func:`_assert_runs_decay`) with its V."""
    from higs_cli.loop import quartic
    from higs_cli.loop.fixed_omega import CLASS_QUARTIC, check_scale, lyapunov_value

    ss = p.ss
    kt = np.array([top * k])
    r = check_scale(loop_data(ss), kt, [np.array([w])])
    assert r.cls is not None and (cls is None or r.cls == cls)
    pc = r.check
    assert pc.passed and pc.decrease_max_eig < 0 < pc.positivity_min_eig
    if r.cls == CLASS_QUARTIC:
        V_of = lambda x, u, gain: quartic.lyapunov_value(ss.A, ss.B, ss.C, top * k, w, r.V, x, u, gain)  # noqa: E731
        size_P = np.abs(r.V.Q)
        size = lambda z: np.einsum("ki,ij,kj->k", _mono(z), size_P, _mono(z))  # noqa: E731
    else:
        P, h, s = r.V
        V_of = lambda x, u, gain: lyapunov_value(ss.A, ss.B, ss.C, kt, np.array([w]), P, h, s, x, u, gain)  # noqa: E731
        size = lambda z: np.einsum("ki,ij,kj->k", np.abs(z), np.abs(P), np.abs(z))  # noqa: E731
    _assert_runs_decay(ss, Controller("higs", (top * k,), (w,)), V_of, size, **runs)
    return r.cls


def _mono(z):
    """|degree-2 monomials| of each row of z (the scale of a quartic form's round-off)."""
    from higs_cli.loop.quartic import monomials

    return np.abs(np.stack([z[:, a] * z[:, b] for a, b in monomials(z.shape[1])], axis=1))


def test_designed_controller_fixed_omega_triples_the_certified_scale():
    """The controller `higs design` delivers for noncollocated_chain2 (k_h = 32.76, omega_h = 2360 rad/s):
    the omega_h-free range ends at 1.008 x K_h, the piecewise-quadratic fixed-omega_h certificate holds at
    more than 3 x that scale (the issue's target), and the exact simulation confirms the loop there, with
    the published V non-increasing along the runs."""
    p, _G0 = _chain()
    k, w = 32.76180013, 2360.488352
    base, top = _designed_case(p, k, w, 1.02)
    assert top >= 3.0 * base
    _assert_certified_scale_holds(p, k, w, top)


def _chain3():
    """A non-collocated three-mass chain: force on mass 3, position of mass 1 (not NI)."""
    from higs_cli.api import as_plant
    from higs_cli.lti.models import mass_spring_chain

    return as_plant(mass_spring_chain([1, 0.8, 0.5], [2000, 1000, 800], [0.4, 0.3, 0.2], force_at=[2],
                                      measure_at=[0]))


def test_three_mass_chain_designed_controller_fixed_omega_triples_the_certified_scale():
    """The controller `higs design` delivers for the three-mass chain (k_h = 27.35, omega_h = 67.47 rad/s):
    the omega_h-free range ends at 1.0 x K_h; the piecewise-quadratic fixed-omega_h certificate stops at
    1.94 x, the quartic one certifies more than 3 x (every scale checked up to 10 x), re-checked in the
    plant's coordinates; at 3 x and at the largest certified scale the exact runs from several initial
    states and after input pulses decay, with the published quartic V non-increasing along them. The
    integrator-mode loop alone is unstable (the sector and the switching carry the certificate)."""
    from higs_cli.loop.fixed_omega import CLASS_PWQ, CLASS_QUARTIC

    p = _chain3()
    ss = p.ss
    k, w = 27.35367240960162, 67.47015815122606
    integ = np.block([[ss.A, ss.B], [w * ss.C, np.zeros((1, 1))]])
    assert np.max(np.linalg.eigvals(integ).real) > 0  # integrator mode alone: unstable
    base, top = _designed_case(p, k, w, 1.05)
    assert top >= 3.0 * base
    slow = float(np.min(np.abs(np.linalg.eigvals(ss.A).imag)))
    runs = dict(period=2 * np.pi / slow, periods=100,
                x0s=[(1e-3, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.1, -0.05, 0.0)])
    assert _assert_certified_scale_holds(p, k, w, 1.5, cls=CLASS_PWQ, **runs) == CLASS_PWQ
    for c in sorted({3.0 * base, top}):
        assert np.max(np.linalg.eigvals(ss.A + c * k * ss.B @ ss.C).real) < 0
        assert _assert_certified_scale_holds(p, k, w, c, **runs) == CLASS_QUARTIC


def test_omega_range_end_points_and_cli(tmp_path):
    """--omega-h-range: one (P, multipliers) for both ends covers the range (affine in omega_h); JSON
    loop.fixed_omega_h; bad ranges are one-line usage errors."""
    p, G0 = _chain()
    ctrl = tmp_path / "c.yaml"
    ctrl.write_text(f"controller:\n  type: higs\n  k_h: [{0.05 / G0}]\n  omega_h: [{W_SLOW}]\n")
    out = tmp_path / "o.json"
    r = CliRunner().invoke(app, ["certify", "noncollocated_chain2", "--controller", str(ctrl), "--omega-h-range",
                                 f"{0.8 * W_SLOW},{1.25 * W_SLOW}", "--json", str(out)])
    assert r.exit_code in (0, 1), r.output
    fx = json.loads(out.read_text())["loop"]["fixed_omega_h"]
    assert fx["omega_h_rad_s"] == [[pytest.approx(0.8 * W_SLOW)], [pytest.approx(1.25 * W_SLOW)]]
    assert (r.exit_code == 0) == (fx["verdict"] == "certified")
    if fx["verdict"] == "certified":
        assert fx["plant_coordinates"]["passed"]
    for bad in ("3", "5,1", "a,b"):
        r = CliRunner().invoke(app, ["certify", "noncollocated_chain2", "--controller", str(ctrl),
                                     "--omega-h-range", bad])
        assert r.exit_code == 2 and "--omega-h-range" in r.output and len(r.output.strip().splitlines()) == 1


@pytest.mark.parametrize("seed", range(4))
def test_decrease_form_is_dV_dt_plus_the_s_procedure_terms(seed):
    """The package's decrease matrix, at random points, against dV/dt and the constraint terms written
    out here from the hybrid dynamics (2 channels, every mode combination)."""
    from higs_cli.loop.fixed_omega import combos, decrease_form, positivity_form

    rng = np.random.default_rng(seed)
    n, m = 4, 2
    A, B, C = rng.normal(size=(n, n)), rng.normal(size=(n, m)), rng.normal(size=(m, n))
    k, om = rng.uniform(0.5, 2, m), rng.uniform(0.1, 5, m)
    P = rng.normal(size=(n + m, n + m))
    P = P + P.T
    a, b, g = rng.uniform(0, 1, m), rng.uniform(0, 1, m), rng.uniform(0, 1, m)
    for G in combos(m):
        I = [i for i in range(m) if i not in G]
        xs = rng.normal(size=n + len(I))
        x = xs[:n]
        u = k * (C @ x)  # gain-mode channels sit on u = k e
        u[I] = xs[n:]
        e = C @ x
        xd = A @ x + B @ u
        ed = C @ xd
        ud = np.where(np.isin(np.arange(m), I), om * e, k * ed)
        xi, xid = np.concatenate([x, u]), np.concatenate([xd, ud])
        want = 2 * xi @ P @ xid
        want += sum(a[i] * u[i] * (k[i] * e[i] - u[i]) + b[i] * e[i] * (k[i] * e[i] - u[i]) for i in I)
        want += sum(g[i] * e[i] * (om[i] * e[i] - k[i] * ed[i]) for i in G)
        got = xs @ decrease_form(A, B, C, k, om, P, G, a, b, g) @ xs
        assert got == pytest.approx(want, rel=1e-10, abs=1e-10)
    xi = rng.normal(size=n + m)
    e, u = C @ xi[:n], xi[n:]
    want = xi @ P @ xi - sum(a[i] * u[i] * (k[i] * e[i] - u[i]) + b[i] * e[i] * (k[i] * e[i] - u[i]) for i in range(m))
    assert xi @ positivity_form(C, k, P, a, b) @ xi == pytest.approx(want, rel=1e-10, abs=1e-10)


def test_sector_facts_used_in_integrator_mode():
    """On the sector (u between 0 and k e) both u (k e - u) >= 0 and e (k e - u) >= 0: exact rational
    brute force over signs and magnitudes."""
    from fractions import Fraction as F

    vals = [F(p, q) for p in range(-6, 7) for q in (1, 3)]
    for k in (F(1, 2), F(2), F(7, 3)):
        for e in vals:
            for s in (F(0), F(1, 4), F(1, 2), F(1)):
                u = s * k * e  # every point of the sector, as a fraction of the way from 0 to k e
                assert u * (k * e - u) >= 0 and e * (k * e - u) >= 0


@pytest.mark.parametrize("seed", range(3))
def test_pieces_of_V_are_continuous_and_the_gain_piece_derivative_is_exact(seed):
    """V's pieces agree on every boundary u_i = (l / N) k_i e_i (exact rational arithmetic on random
    data), and in gain mode the decrease matrix with s is d/dt (V - s F) + g F: compared with a central
    difference of V - s F along the exact gain-mode flow expm((A + B K C) t) x."""
    from fractions import Fraction as Fr

    from scipy.linalg import expm

    from higs_cli.loop.fixed_omega import decrease_form, region_P, switch_forms

    rng = np.random.default_rng(seed)
    n, m, N = 3, 1, 4
    rat = lambda a: np.vectorize(lambda v: Fr(int(round(v * 8)), 8), otypes=[object])(a)
    C, k = rat(rng.normal(size=(m, n))), np.array([Fr(3, 2)], object)
    P = rat(rng.normal(size=(n + m, n + m)))
    P = P + P.T
    h = [rat(rng.normal(size=(N - 1, n + m)))]
    for l in range(1, N):
        x = rat(rng.normal(size=n))
        xi = np.concatenate([x, [Fr(l, N) * k[0] * (C @ x)[0]]])  # on the boundary between pieces l - 1 and l
        assert xi @ region_P(P, h, C, k, (l - 1,), N) @ xi == xi @ region_P(P, h, C, k, (l,), N) @ xi
    x = rat(rng.normal(size=n))  # gain mode continues the last piece
    xi = np.concatenate([x, [k[0] * (C @ x)[0]]])
    assert xi @ region_P(P, h, C, k, (N - 1,), N) @ xi == xi @ region_P(P, h, C, k, (N,), N) @ xi
    # the gain-mode derivative, in float
    A, B = rng.normal(size=(n, n)) - 2 * np.eye(n), rng.normal(size=(n, m))
    Cf, kf, om = C.astype(float), np.array([1.5]), np.array([0.7])
    Pf = region_P(P.astype(float), [h[0].astype(float)], Cf, kf, (N,), N)
    s, g = np.array([0.3]), np.array([0.4])
    Acl = A + kf[0] * B @ Cf
    x0 = rng.normal(size=n)

    def W(t):
        x = expm(Acl * t) @ x0
        u = kf * (Cf @ x)
        xi = np.concatenate([x, u])
        e, ed = Cf @ x, Cf @ (A @ x + B @ u)
        return xi @ Pf @ xi - s[0] * (om[0] * e[0] ** 2 - kf[0] * e[0] * ed[0]), om[0] * e[0] ** 2 - kf[0] * e[0] * ed[0]

    dt = 1e-5
    want = (W(dt)[0] - W(-dt)[0]) / (2 * dt) + g[0] * W(0)[1]
    got = x0 @ decrease_form(A, B, Cf, kf, om, Pf, (0,), None, None, g, s) @ x0
    assert got == pytest.approx(want, rel=1e-6, abs=1e-8)
    F, _dF = switch_forms(kf, om, 0, Cf, Cf @ Acl, Cf @ Acl @ Acl)
    assert x0 @ F @ x0 == pytest.approx(W(0)[1], rel=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_quartic_forms_are_dV_dt_plus_the_s_procedure_terms(seed):
    """The quartic certificate's Gram targets, at random points, against V and dV/dt written out here:
    V_I = m' Q m, V_G = V_I(x, k C x) - F sigma_J, the derivatives by a five-point difference (exact for
    quartics), the sector factors and F from the hybrid dynamics; and m' Z m = 0 for the zero forms."""
    from higs_cli.loop import quartic

    rng = np.random.default_rng(seed)
    n = 3
    A, B, C = rng.normal(size=(n, n)), rng.normal(size=(n, 1)), rng.normal(size=(1, n))
    k, om = rng.uniform(0.5, 2), rng.uniform(0.1, 5)
    nm = len(quartic.monomials(n + 1))
    Q = rng.normal(size=(nm, nm))
    Q = Q + Q.T

    def psd(size):
        M = rng.normal(size=(size, size))
        return M @ M.T

    sig = {"dI": [psd(n + 1) for _ in range(3)], "pI": [psd(n + 1) for _ in range(3)], "J": psd(n),
           "dG": psd(n), "pG": psd(n)}
    decI, posI, decG, posG = quartic.forms(quartic.dynamics(A, B, C, k, om), Q, sig)

    def m_of(v):
        return np.array([v[a] * v[b] for a, b in quartic.monomials(len(v))])

    def VI(xi):
        mv = m_of(xi)
        return mv @ Q @ mv

    def F(x):
        e, ed = (C @ x)[0], (C @ (A @ x + B[:, 0] * k * (C @ x)[0]))[0]
        return om * e ** 2 - k * e * ed

    def VG(x):
        return VI(np.concatenate([x, k * (C @ x)])) - F(x) * (x @ sig["J"] @ x)

    def ddt(fun, z, vel, h=1e-3):
        return (-fun(z + 2 * h * vel) + 8 * fun(z + h * vel) - 8 * fun(z - h * vel) + fun(z - 2 * h * vel)) / (12 * h)

    for _ in range(5):
        x = rng.normal(size=n)
        e = (C @ x)[0]
        u = rng.uniform(0, 1) * k * e  # a point of the sector
        xi = np.concatenate([x, [u]])
        vel = np.concatenate([A @ x + B[:, 0] * u, [om * e]])
        cs = [u * (k * e - u), e * (k * e - u), e * u]
        want = -ddt(VI, xi, vel) - sum(2 * c * (xi @ s @ xi) for c, s in zip(cs, sig["dI"]))
        assert m_of(xi) @ decI @ m_of(xi) == pytest.approx(want, rel=1e-6, abs=1e-6)
        want = VI(xi) - sum(2 * c * (xi @ s @ xi) for c, s in zip(cs, sig["pI"]))
        assert m_of(xi) @ posI @ m_of(xi) == pytest.approx(want, rel=1e-10, abs=1e-10)
        velx = (A + k * B @ C) @ x
        want = -ddt(VG, x, velx) - F(x) * (x @ sig["dG"] @ x)
        assert m_of(x) @ decG @ m_of(x) == pytest.approx(want, rel=1e-6, abs=1e-6)
        want = VG(x) - F(x) * (x @ sig["pG"] @ x)
        assert m_of(x) @ posG @ m_of(x) == pytest.approx(want, rel=1e-10, abs=1e-10)
        for Z in quartic.zero_forms(n + 1)[::7]:
            assert m_of(xi) @ Z @ m_of(xi) == pytest.approx(0.0, abs=1e-12)


def test_quartic_gram_projection_matches_the_form_exactly():
    """The re-check's projection: a perturbed Gram matrix, projected onto the coefficients of a target
    form, represents that form exactly (rational arithmetic), and coefficients() is the polynomial."""
    from fractions import Fraction as Fr

    from higs_cli.loop import quartic

    rng = np.random.default_rng(5)
    nv = 3
    nm = len(quartic.monomials(nv))
    rat = lambda a: np.vectorize(lambda v: Fr(int(round(v * 64)), 64), otypes=[object])(a)  # noqa: E731
    T = rat(rng.normal(size=(nm, nm)))
    T = T + T.T
    G = quartic._project(T + rat(1e-3 * rng.normal(size=(nm, nm))), T)
    assert quartic.coefficients(G) == quartic.coefficients(T)
    v = rat(rng.normal(size=nv))
    mv = np.array([v[a] * v[b] for a, b in quartic.monomials(nv)], object)
    assert mv @ G @ mv == mv @ T @ mv


def test_quartic_certificate_for_an_omega_range_holds_inside_it():
    """One quartic certificate for both ends of [0.9, 1.1] x the designed omega_h of the three-mass chain
    at 3 x K_h (affine in omega_h: it covers the segment); exact runs at the middle omega_h decay, and
    the quartic V of that omega_h (V_G contains F, which depends on omega_h) never increases along them."""
    from higs_cli.loop import quartic
    from higs_cli.loop.fixed_omega import CLASS_QUARTIC, check_scale

    p = _chain3()
    ss = p.ss
    k, w = 3 * 27.35367240960162, 67.47015815122606
    r = check_scale(loop_data(ss), np.array([k]), [np.array([0.9 * w]), np.array([1.1 * w])])
    assert r.cls == CLASS_QUARTIC and r.check.passed
    wm = 1.02 * w  # inside the range, not its middle
    slow = float(np.min(np.abs(np.linalg.eigvals(ss.A).imag)))
    _assert_runs_decay(ss, Controller("higs", (k,), (wm,)),
                       lambda x, u, gain: quartic.lyapunov_value(ss.A, ss.B, ss.C, k, wm, r.V, x, u, gain),
                       lambda z: np.einsum("ki,ij,kj->k", _mono(z), np.abs(r.V.Q), _mono(z)),
                       period=2 * np.pi / slow, periods=100, x0s=[(1e-3, 0.0, 0.0, 0.0, 0.0, 0.0)])
