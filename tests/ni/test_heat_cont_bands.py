"""Every violation band of the published heat_cont benchmark, each edge to 9 digits (issue 21, item 4).

heat_cont (200 states, SISO, heat in at node 67, temperature out at node 133) has a tridiagonal A, so
(jwI - A)^-1 B is one O(n) three-term (Thomas) solve, done here in 40-digit mpmath: the oracle of
lambda_min(j(G - G^*)) = -2 Im G(jw) shares no code with the tool (no Hessenberg or modal basis, no
LAPACK, no double precision). Its transfer function has 200 poles and 66 + 67 = 133 zeros, all real
and negative (eigenvalues of the symmetric tridiagonal blocks), so arg G(jw) falls from 0 to
-67 pi / 2: Im G changes sign at least 33 times, and G(jw) ~ 1e-230 at 1e6 rad/s, far below
eps ||C|| ||X|| (a normwise round-off floor hides every band above ~80 rad/s).

The oracle grid has a ratio of 1.0116 between neighbours; the closest two sign changes the oracle
finds are a ratio 1.14 apart, so no pair of sign changes falls between two grid points. Each sign
change is refined in mpmath (the Illinois method on the grid's bracket, to 1e-14 relative). An edge counts as
well-conditioned when rounding every entry of A, B, C to eps of its magnitude can move it by at
most 1e-11 relative: the first-order radius of lambda_min there (2 eps (|C||X| + |Z||A||X| + |Z||B|),
from the 40-digit X and Z) over |w d lambda/dw| at the edge. At such an edge the tool must agree to
9 significant digits (|w_tool - w_oracle| <= 5e-10 w_oracle).

Reads the plant from ../shared/real_models (or HIGS_REAL_MODELS) with the project's own loader; it
is not copied into the project. Skipped where the models are absent.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import REAL_MODELS as _FOLDER  # noqa: E402

REAL_MODELS = _FOLDER if (_FOLDER / "heat_cont.yaml").is_file() else None

needs_models = pytest.mark.skipif(REAL_MODELS is None, reason="../shared/real_models (heat_cont) not present")

DPS = 40
EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def plant():
    from higs_cli import load_plant

    return load_plant(str(REAL_MODELS / "heat_cont.yaml"))


class _Oracle:
    """lambda_min(j(G - G^*)) of a SISO plant with tridiagonal A, in DPS-digit arithmetic."""

    def __init__(self, ss):
        import mpmath as mp

        A = ss.A
        n = A.shape[0]
        assert np.count_nonzero(np.triu(A, 2)) == 0 and np.count_nonzero(np.tril(A, -2)) == 0  # tridiagonal
        assert ss.B.shape[1] == 1 and ss.C.shape[0] == 1 and not np.any(ss.D)
        self.mp, self.n = mp, n
        self.A, self.b, self.c = A, ss.B[:, 0], ss.C[0]
        self.d = [mp.mpf(float(x)) for x in np.diag(A)]
        self.lo = [mp.mpf(float(x)) for x in np.diag(A, -1)]
        self.up = [mp.mpf(float(x)) for x in np.diag(A, 1)]

    def _thomas(self, s, sub, sup, rhs):
        """Solve (s I - A) x = rhs for tridiagonal A given by (diag d, sub, sup); no pivoting is
        needed: s I - A is diagonally dominant here (|s + 808.02| >= 808.02 = 2 x 404.01)."""
        n = self.n
        cp, dp = [None] * n, [None] * n
        den = s - self.d[0]
        cp[0] = -sup[0] / den
        dp[0] = rhs[0] / den
        for i in range(1, n):
            den = (s - self.d[i]) + sub[i - 1] * cp[i - 1]
            if i < n - 1:
                cp[i] = -sup[i] / den
            dp[i] = (rhs[i] + sub[i - 1] * dp[i - 1]) / den
        x = [None] * n
        x[-1] = dp[-1]
        for i in range(n - 2, -1, -1):
            x[i] = dp[i] - cp[i] * x[i + 1]
        return x

    def lam(self, w):
        mp = self.mp
        with mp.workdps(DPS):
            x = self._thomas(mp.mpc(0, w), self.lo, self.up, [mp.mpf(float(v)) for v in self.b])
            g = mp.fsum(mp.mpf(float(self.c[i])) * x[i] for i in np.nonzero(self.c)[0])
            return -2 * g.imag  # j(G - G^*) for a scalar G

    def radius(self, w) -> float:
        """2 eps (|C||X| + |Z||A||X| + |Z||B|) with the 40-digit X and Z (Z^T solves with A^T)."""
        mp = self.mp
        with mp.workdps(DPS):
            s = mp.mpc(0, w)
            x = self._thomas(s, self.lo, self.up, [mp.mpf(float(v)) for v in self.b])
            z = self._thomas(s, self.up, self.lo, [mp.mpf(float(v)) for v in self.c])
            ax = np.array([float(abs(v)) for v in x])
            az = np.array([float(abs(v)) for v in z])
        return float(2 * EPS * (np.abs(self.c) @ ax + az @ np.abs(self.A) @ ax + az @ np.abs(self.b)))

    def root(self, a, b) -> float:
        """The sign change in [a, b], by the Illinois method (regula falsi that halves the weight of
        a stale end) in log w, kept bracketing, to a bracket 1e-14 relative wide."""
        mp = self.mp
        with mp.workdps(DPS):
            ua, ub = mp.log(a), mp.log(b)
            fa, fb = self.lam(mp.exp(ua)), self.lam(mp.exp(ub))
            assert fa * fb < 0
            last = None
            while ub - ua > mp.mpf("1e-14"):
                u = (ua * fb - ub * fa) / (fb - fa)
                if not ua < u < ub:
                    u = (ua + ub) / 2
                f = self.lam(mp.exp(u))
                if f == 0:
                    return float(mp.exp(u))
                if (f < 0) == (fa < 0):
                    ua, fa = u, f
                    if last == "a":
                        fb = fb / 2
                    last = "a"
                else:
                    ub, fb = u, f
                    if last == "b":
                        fa = fa / 2
                    last = "b"
            return float(mp.exp((ua + ub) / 2))

    def slope(self, w) -> float:
        mp = self.mp
        with mp.workdps(DPS):
            h = mp.mpf(w) * mp.mpf("1e-12")
            return float((self.lam(w + h) - self.lam(w - h)) / (2 * h))


@pytest.fixture(scope="module")
def oracle_bands(plant):
    """[(lo, hi, lo_cond, hi_cond)] of the oracle: hi = None for the band open to infinity."""
    o = _Oracle(plant.ss)
    ws = np.logspace(-3, 6.2, 1840)
    vals = np.array([float(o.lam(w)) for w in ws])
    assert np.all(vals != 0)
    sc = np.where(np.sign(vals[:-1]) != np.sign(vals[1:]))[0]
    edges = [o.root(ws[i], ws[i + 1]) for i in sc]
    # the grid is fine enough: the closest two sign changes are > 10 grid steps apart
    ratios = np.array(edges[1:]) / np.array(edges[:-1])
    assert np.min(ratios) > (ws[1] / ws[0]) ** 10
    conds = [o.radius(w) / abs(w * o.slope(w)) for w in edges]
    assert vals[0] > 0  # NI at low frequency: bands start at a sign change
    out = []
    for k in range(0, len(edges), 2):
        lo, clo = edges[k], conds[k]
        hi, chi = (edges[k + 1], conds[k + 1]) if k + 1 < len(edges) else (None, 0.0)
        out.append((lo, hi, clo, chi))
    if len(edges) % 2:
        assert vals[-1] < 0  # the last band stays open to the end of the grid (and to infinity)
    return out, o


@needs_models
def test_heat_cont_every_band_with_its_own_edges(plant, oracle_bands):
    from higs_cli.ni.core import certify

    bands_o, o = oracle_bands
    assert len(bands_o) == 17  # the 60-digit audit's count: 33 sign changes (arg G falls to -67 pi/2)
    r = certify(plant)
    assert r.verdict.value == "not_ni"
    got = sorted(r.violation_bands, key=lambda b: b.lo_outer)
    assert len(got) == len(bands_o), [(b.lo_rad_s, b.hi_rad_s) for b in got]
    well = 0
    for b, (lo, hi, clo, chi) in zip(got, bands_o):
        for tool, orc, cond in ((b.lo_rad_s, lo, clo), (b.hi_rad_s, hi, chi)):
            if orc is None:  # open to infinity: the tool says so, and not as an undecided edge
                assert tool is None and not b.edge_limited_by_roundoff
                continue
            if cond <= 1e-11:
                well += 1
                assert tool is not None, (b, orc, cond)
                assert abs(tool - orc) <= 5e-10 * orc, (tool, orc, cond)
            elif tool is not None:  # an ill-conditioned edge may still be given; it must be close
                assert abs(tool - orc) <= max(100 * cond, 5e-10) * orc, (tool, orc, cond)
        # the worst point is a real violation of the size the tool says (and inside its band)
        v = float(o.lam(b.at_rad_s))
        assert v < 0 and abs(b.worst - v) <= 1e-6 * abs(v), (b.worst, v)
        assert b.lo_outer <= b.at_rad_s <= (b.hi_outer if b.hi_outer is not None else np.inf)
    assert not any(b.lo_outer <= 120.0 <= (b.hi_outer or np.inf) for b in got)  # NI holds at 120 rad/s
    assert well == 33  # every finite edge of this plant is well-conditioned (measured: cond <= 7.5e-13)


def _mp_lam(A, B, C, w, dps=40):
    """lambda_min(j(G - G^*)) at w from an mpmath LU solve with the matrices as given."""
    import mpmath as mp

    with mp.workdps(dps):
        M = mp.mpc(0, w) * mp.eye(A.shape[0]) - mp.matrix(A.tolist())
        G = mp.matrix(C.tolist()) * (mp.inverse(M) * mp.matrix(B.tolist()))
        H = mp.matrix(G.rows, G.rows)
        for a in range(G.rows):
            for b in range(G.rows):
                H[a, b] = mp.mpc(0, 1) * (G[a, b] - mp.conj(G[b, a]))
        ev = mp.eighe(H, eigvals_only=True)
        return float(min(ev[i] for i in range(G.rows)))


@pytest.mark.parametrize("n", [24, 70])  # LAPACK LU per frequency (<= 60 states); the Hessenberg elimination
def test_certified_bound_covers_the_error_of_a_dense_plant(n):
    """The a posteriori bound of the certified evaluation covers its actual error (40-digit oracle) on a
    dense, stable, non-normal 2x2 plant, from below the poles to far above them."""
    from higs_cli.ni.bands import Evaluator
    from higs_cli.plant import StateSpace

    rng = np.random.default_rng(5)
    A = rng.normal(size=(n, n)) - (np.sqrt(n) + 1.0) * np.eye(n)
    B, C = rng.normal(size=(n, 2)), rng.normal(size=(2, n))
    ev = Evaluator(StateSpace(A, B, C, np.zeros((2, 2))), np.linalg.eigvals(A))
    w = np.array([0.05, 7.0, 3e3])
    lam, err, _ = ev.certified(w)
    for k in range(w.size):
        exact = _mp_lam(A, B, C, w[k])
        assert abs(lam[k, 0] - exact) <= err[k], (w[k], lam[k, 0], exact, err[k])
        assert err[k] <= 1e-6 * max(abs(exact), 1e-300) or err[k] < 1e-12  # and it is not vacuous


def test_certified_evaluation_is_relative_on_a_chain():
    """A 30-node non-collocated diffusion chain (in at node 3, out at node 27): lambda_min at 1e4 rad/s
    is ~1e-59, some 1e-43 of the normwise floor 100 n eps ||C|| ||X||; the certified value matches 40 digits to 1e-10 relative
    and decides its sign, where the normwise floor cannot."""
    from higs_cli.ni.bands import Evaluator
    from higs_cli.plant import StateSpace

    n = 30
    A = -2.0 * np.eye(n) + np.eye(n, k=1) + np.eye(n, k=-1)
    A *= 50.0
    B = np.zeros((n, 1))
    C = np.zeros((1, n))
    B[3, 0], C[0, 27] = 1.0, 1.0
    ev = Evaluator(StateSpace(A, B, C, np.zeros((1, 1))), np.linalg.eigvals(A))
    for w in (10.0, 3e2, 1e4):
        lam, err, rd = ev.certified(np.array([w]))
        _, floor = ev.lam(np.array([w]))
        exact = _mp_lam(A, B, C, w)
        assert abs(lam[0, 0] - exact) <= 1e-10 * abs(exact) and err[0] + rd[0] < abs(exact)
    assert abs(exact) < 1e-40 * floor[0]
