"""Exact sign changes of the eigenvalues of H(w) = j(G(jw) - G(jw)^*) for a state-space model.

Decision method (docs/theory.md §3): candidates from the even pencil of F(s) = s (G(s) - D),
whose imaginary eigenvalues are the w where det H(w) = 0, or (where A is block diagonal or has a
modal basis) from the covering of :mod:`higs_cli.ni.structured`, which needs no such eigenvalue
problem (:func:`higs_cli.ni.core.frequency_candidates` chooses). An eigenvalue list is never trusted on
its own: the candidates, the mode frequencies and a coarse safety net of points cut the axis into
intervals; lambda_min(H) is evaluated between them, every observed sign change is bracketed and
refined by brentq to ~1e-13 relative, and the band ends w -> 0 and w -> inf are decided by the
asymptotic expansions (see :mod:`higs_cli.ni.checks`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from higs_cli.ni.result import ViolationBand, true_runs
from higs_cli.plant import StateSpace

_EPS = np.finfo(float).eps


# up to this many states every frequency is a dense LAPACK LU solve with jwI - H, as it always was
# (cheap at this size, and the small-plant verdicts keep their exact round-off); above it the
# O(n^2) Hessenberg elimination of :mod:`higs_cli.ni.hessenberg`
DENSE_MAX_STATES = 60


class Evaluator:
    """lambda_min(H(w)) and its round-off level, with one Hessenberg reduction of A.

    A = Q H Q^T once (O(n^3), computed on first use); then every frequency is an O(n^2 m) solve with
    jwI - H (:mod:`higs_cli.ni.hessenberg`; O(n m) when A is block diagonal, as in modal form), and no
    (frequencies x n x n) stack is ever formed (that stack was the memory of large plants).
    The round-off level is estimated, not bounded: a floor kappa * eps * (||C|| ||X|| + ||D||),
    X = (jwI - A)^-1 B, and 8x the difference to a second, independent evaluation in other
    coordinates (``alt``, usually the original ones). A worst-case backward-error bound
    (times ||A|| / dist(jw, spec A)) would hide real violations next to lightly damped modes.
    """

    CHUNK = 256  # frequencies per batch of the O(n m) work arrays
    DIRECT_MAX = 2  # up to this many frequencies before the reduction exists: LU solves instead

    def __init__(self, ss: StateSpace, poles: np.ndarray, alt: StateSpace | None = None):
        self.ss = ss
        self.Dk = ss.D - 0.5 * (ss.D + ss.D.T)  # only the skew part of D enters H(w)
        self.n = ss.n_states
        self.normC = np.linalg.norm(ss.C)
        self.normD = np.linalg.norm(ss.D)
        self.poles = poles
        self.kappa = 100.0 * max(self.n, 1)
        self.alt = Evaluator(alt, poles) if alt is not None else None
        self.calls = 0
        self._hess = None

    def _factor(self):
        """(H, Q, Q^T B, C Q, Q is I), computed on first use."""
        if self._hess is None:
            from scipy.linalg import hessenberg

            A = np.asarray(self.ss.A, float)
            if not np.any(np.tril(A, -2)):
                # already upper Hessenberg (e.g. a block-diagonal modal form with 1x1 and 2x2 blocks): the
                # reduction would be H = A, Q = I exactly (every Householder vector is zero), at O(n^3) cost
                H, Q = A.copy(), np.eye(self.n)
            else:
                H, Q = hessenberg(A, calc_q=True)
            self._hess = (H, Q, Q.T @ self.ss.B, self.ss.C @ Q, bool(np.array_equal(Q, np.eye(self.n))))
        return self._hess

    def _solve(self, omega: np.ndarray, left: bool = False, R: np.ndarray | None = None) -> np.ndarray:
        """(jw I - H)^-1 Q^T B per frequency, or with ``left`` C Q (jw I - H)^-1: (nf, n, m) / (nf, p, n);
        NaN at a frequency where jw I - H is exactly singular (on an imaginary-axis pole). ``R``, in the
        Hessenberg coordinates, replaces Q^T B (C Q with ``left``), one right-hand side per frequency
        ((nf, n, m) / (nf, p, n)): the residuals of an iterative refinement."""
        from higs_cli.ni.hessenberg import hessenberg_solve

        H, _, Bq, Cq, _ = self._factor()
        if R is None:
            R = Cq if left else Bq
        R3 = np.swapaxes(R, -1, -2) if left else R  # the left solve is (sI - H^T) Z^T = R^T
        if self.n <= DENSE_MAX_STATES:
            return self._solve_dense(H, omega, R3, left)
        if not left:
            return hessenberg_solve(H, 1j * omega, R3)
        # reversing the state order makes H^T upper Hessenberg
        out = hessenberg_solve(np.ascontiguousarray(H[::-1, ::-1].T), 1j * omega, R3[..., ::-1, :])[:, ::-1]
        return np.swapaxes(out, 1, 2)

    @staticmethod
    def _solve_dense(H: np.ndarray, omega: np.ndarray, R: np.ndarray, left: bool) -> np.ndarray:
        """LAPACK LU solves with jwI - H (or its transpose), one frequency at a time; ``R`` (n, q) for
        every frequency or (nf, n, q), one per frequency."""
        n = H.shape[0]
        out = np.full((omega.size,) + R.shape[-2:], np.nan, complex)
        for k, w in enumerate(omega):
            M = 1j * w * np.eye(n) - H
            try:
                out[k] = np.linalg.solve(M.T if left else M, R if R.ndim == 2 else R[k])
            except np.linalg.LinAlgError:
                pass
        return np.swapaxes(out, 1, 2) if left else out

    def herm(self, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(H(w) stack (nf, p, p), round-off floor (nf,))."""
        omega = np.atleast_1d(np.asarray(omega, float))
        self.calls += omega.size
        if self.n == 0:
            G = np.broadcast_to(self.Dk.astype(complex), (omega.size,) + self.Dk.shape)
            xn = np.zeros(omega.size)
        else:
            Cq = self._factor()[3]
            G = np.empty((omega.size,) + self.Dk.shape, complex)
            xn = np.empty(omega.size)
            for s0 in range(0, omega.size, self.CHUNK):  # the (nf, n, m) solutions a chunk at a time
                X = self._solve(omega[s0:s0 + self.CHUNK])
                G[s0:s0 + X.shape[0]] = Cq[None] @ X + self.Dk[None]
                xn[s0:s0 + X.shape[0]] = np.linalg.norm(X, axis=(1, 2))  # Frobenius: any orthogonal coordinates
        Hs = 1j * (G - np.conj(np.swapaxes(G, 1, 2)))
        tol = self.kappa * _EPS * (self.normC * xn + self.normD)
        return 0.5 * (Hs + np.conj(np.swapaxes(Hs, 1, 2))), tol

    def lam(self, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(eigenvalues ascending (nf, p), round-off level (nf,))."""
        Hs, tol = self.herm(omega)
        bad = ~np.all(np.isfinite(Hs), axis=(1, 2))
        Hs[bad] = 0.0
        lam = np.linalg.eigvalsh(Hs)
        lam[bad] = np.nan
        if self.alt is not None:
            la, ta = self.alt.lam(omega)
            diff = np.abs(la[:, 0] - lam[:, 0])
            # the alternative's own floor is not used: it is not invariant under a diagonal rescaling
            # of a badly scaled realization; the disagreement of the two evaluations covers its error
            tol = np.maximum(tol, 8.0 * np.where(np.isfinite(diff), diff, np.inf))
        return lam, tol

    def data_radius(self, omega: np.ndarray, bounds=None) -> np.ndarray:
        """How far entries known to eps of their own magnitude can move H(w), to first order.

        dG = dC X + Z dA X + Z dB + dD with X = (jwI - A)^-1 B, Z = C (jwI - A)^-1, all in the
        coordinates of this evaluator's realization (the data as given); |dM| <= eps |M| entrywise,
        or ``bounds`` = (dA, dB, dC, dD) given absolutely (a precision box)."""
        omega = np.atleast_1d(np.asarray(omega, float))
        ss, n = self.ss, self.n
        out = np.empty(omega.size)
        if n == 0:
            out[:] = self._radius_from(np.zeros((1, 0, ss.n_inputs)), np.zeros((1, ss.n_outputs, 0)), bounds)[0]
            return out
        if n <= DENSE_MAX_STATES:  # one frequency at a time, exactly as it always was
            H, Q, Bq, Cq, _ = self._factor()
            for k, w in enumerate(omega):
                M = 1j * w * np.eye(n) - H
                try:
                    Xq = np.linalg.solve(M, Bq)
                    Zq = np.linalg.solve(M.T, Cq.T).T
                except np.linalg.LinAlgError:
                    out[k] = np.inf
                    continue
                out[k] = self._radius_from(np.abs(Q @ Xq)[None], np.abs(Zq @ Q.T)[None], bounds)[0]
            return out
        m, p = ss.B.shape[1], ss.C.shape[0]
        for s0 in range(0, omega.size, self.CHUNK):
            w = omega[s0:s0 + self.CHUNK]
            nf = w.size
            if self._hess is None and nf <= self.DIRECT_MAX:
                aX, aZ = self._direct(w)  # a point or two (G(0)): LU solves are cheaper than the reduction
            else:
                Q, q_eye = self._factor()[1], self._factor()[4]
                Xq, Zq = self._solve(w), self._solve(w, left=True)
                if q_eye:  # A was already Hessenberg (e.g. block-diagonal modal form): Q = I exactly
                    aX, aZ = np.abs(Xq), np.abs(Zq)
                else:  # back to the given coordinates in one product each: X = Q Xq, Z = Zq Q^T
                    aX = np.abs(Q @ Xq.transpose(1, 0, 2).reshape(n, nf * m)).reshape(n, nf, m).transpose(1, 0, 2)
                    aZ = np.abs(Zq.reshape(nf * p, n) @ Q.T).reshape(nf, p, n)
            out[s0:s0 + nf] = self._radius_from(aX, aZ, bounds)
        return out

    REFINE_STEPS = 2  # steps of iterative refinement of X and Z (each one solve and one residual)

    def certified(self, omega: np.ndarray, bounds=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(eigenvalues of H(w) ascending (nf, p), a bound on their evaluation error (nf,), the data
        radius (nf,)), all in the coordinates of this evaluator's realization (the data as given).

        X = (jwI - A)^-1 B and Z = C (jwI - A)^-1 are solved in the Hessenberg coordinates, taken back
        and refined against their residuals R = B - (jwI - A) X, Rz = C - Z (jwI - A), formed in the
        given coordinates (fixed-precision iterative refinement: it makes the solve componentwise
        backward stable where the Hessenberg/modal solve is only normwise so). The evaluation error
        is then bounded a posteriori: C X - G = Z R exactly, and forming R in floating point errs
        by at most gamma_k (|B| + w |X| + |A||X|), k the most nonzeros in a row of A plus 2; so
        |dG| <= |Z| (|R| + gamma_k (|B| + w|X| + |A||X|)) + gamma_c |C||X| (c nonzeros per row of C),
        |d lambda| <= 2 || |dG| ||_2, plus the Hermitian eigensolver's 10 p eps ||H||_2 when p > 1.
        Unlike the floor kappa eps ||C|| ||X||, this is relative: a value of 1e-21 decides where the
        data decide it (a heat chain's transfer between distant nodes falls as w^-67). The data
        radius is :meth:`data_radius`'s expression from the refined X and Z."""
        omega = np.atleast_1d(np.asarray(omega, float))
        if omega.size > self.CHUNK:  # the (nf, n, m) work arrays a chunk at a time
            parts = [self.certified(omega[s0:s0 + self.CHUNK], bounds) for s0 in range(0, omega.size, self.CHUNK)]
            return tuple(np.concatenate([q[i] for q in parts]) for i in range(3))
        ss, n = self.ss, self.n
        A, B, C = ss.A, ss.B, ss.C
        p = C.shape[0]
        if n == 0:
            lam, _ = self.lam(omega)
            return lam, 4 * _EPS * np.abs(lam[:, 0]), self.data_radius(omega, bounds)
        Q, q_eye = self._factor()[1], self._factor()[4]
        aA, aB, aC = np.abs(A), np.abs(B), np.abs(C)
        gam = lambda k: k * _EPS / (1 - k * _EPS)  # noqa: E731 - the standard gamma_k
        g_a = gam(int(np.max(np.count_nonzero(A, axis=1), initial=0)) + 2)
        g_c = gam(max(int(np.max(np.count_nonzero(C, axis=1), initial=0)), 1))
        s = (1j * omega)[:, None, None]

        def to_h(Y, left):  # given -> Hessenberg coordinates (Q^T Y, or Y Q for a left vector)
            return Y if q_eye else (Y @ Q if left else Q.T @ Y)

        def from_h(Y, left):
            return Y if q_eye else (Y @ Q.T if left else Q @ Y)

        nf = omega.size
        if np.count_nonzero(A) <= 0.1 * n * n:  # a sparse A (a discretized PDE): O(nnz) products
            from scipy.sparse import csr_matrix

            As, aAs = csr_matrix(A), csr_matrix(aA)
            ax = lambda M, Y: (M @ np.moveaxis(Y, 0, 1).reshape(n, -1)).reshape(n, nf, -1).swapaxes(0, 1)  # noqa: E731
            za = lambda Y: (As.T @ np.moveaxis(Y, 2, 0).reshape(n, -1)).reshape(n, nf, p).transpose(1, 2, 0)  # noqa: E731
        else:
            As = aAs = None
            ax = lambda M, Y: M @ Y  # noqa: E731
            za = lambda Y: Y @ A  # noqa: E731
        AX = lambda Y: ax(As if As is not None else A, Y)  # noqa: E731
        X = from_h(self._solve(omega), False)
        Z = from_h(self._solve(omega, left=True), True)
        for _ in range(self.REFINE_STEPS):
            R = B[None] - (s * X - AX(X))
            Rz = C[None] - (s * Z - za(Z))
            X = X + from_h(self._solve(omega, R=to_h(R, False)), False)
            Z = Z + from_h(self._solve(omega, left=True, R=to_h(Rz, True)), True)
        R = B[None] - (s * X - AX(X))
        aX, aZ = np.abs(X), np.abs(Z)
        aAX = ax(aAs if aAs is not None else aA, aX)
        Rb = np.abs(R) + g_a * (aB[None] + np.abs(omega)[:, None, None] * aX + aAX)
        EG = aZ @ Rb + g_c * (aC[None] @ aX)
        G = C[None] @ X + self.Dk[None]
        Hs = 1j * (G - np.conj(np.swapaxes(G, 1, 2)))
        Hs = 0.5 * (Hs + np.conj(np.swapaxes(Hs, 1, 2)))
        bad = ~(np.all(np.isfinite(Hs), axis=(1, 2)) & np.all(np.isfinite(EG), axis=(1, 2)))
        Hs[bad] = 0.0
        EG[bad] = 0.0
        lam = np.linalg.eigvalsh(Hs)
        nH = np.max(np.abs(lam), axis=1)
        err = 2.0 * np.linalg.norm(EG, 2, axis=(1, 2)) + (10 * p * _EPS * nH if p > 1 else 4 * _EPS * nH)
        lam[bad] = np.nan
        err[bad] = np.inf
        rd = self._radius_from(aX, aZ, bounds)
        rd[bad] = np.inf
        return lam, err, rd

    def _radius_from(self, aX: np.ndarray, aZ: np.ndarray, bounds=None) -> np.ndarray:
        """:meth:`data_radius` from |X| (nf, n, m) and |Z| (nf, p, n) in the given coordinates: the one
        definition, 2 || |dC||X| + |Z||dA||X| + |Z||dB| + skew |dD| ||_2 (inf where not finite)."""
        ss = self.ss
        if bounds is None:
            eA, eB, eC, eD0 = (_EPS * np.abs(M) for M in (ss.A, ss.B, ss.C, ss.D))
        else:
            eA, eB, eC, eD0 = (np.asarray(M, float) for M in bounds)
        # only the skew part of dD enters H: the diagonal of D cannot move it
        eD = (eD0 + eD0.T) * (1 - np.eye(eD0.shape[0])) if eD0.size else 0.0
        nf, p, n = aZ.shape
        E = eC[None] @ aX + (aZ.reshape(nf * p, n) @ eA).reshape(nf, p, n) @ aX + aZ @ eB[None] + eD
        fin = np.all(np.isfinite(E), axis=(1, 2))
        r = 2.0 * np.linalg.norm(np.where(np.isfinite(E), E, 0.0), 2, axis=(1, 2))
        return np.where(fin, r, np.inf)

    def lam_min_certified(self, w: float) -> tuple[float, float, float]:
        """(lambda_min, its evaluation error bound, the data radius) at one frequency (:meth:`certified`)."""
        lam, err, rd = self.certified(np.array([w]))
        return float(lam[0, 0]), float(err[0]), float(rd[0])

    def _direct(self, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(|X|, |Z|) by LU solves with jwI - A in the given coordinates (NaN where singular)."""
        from higs_cli.lti.structure import solve

        A, B, C = self.ss.A, self.ss.B, self.ss.C
        aX = np.full((omega.size,) + B.shape, np.nan)
        aZ = np.full((omega.size,) + C.shape, np.nan)
        for k, w in enumerate(omega):
            M = 1j * w * np.eye(self.n) - A
            try:  # block by block for a block-diagonal A (the same numbers as one dense LU)
                aX[k] = np.abs(solve(M, B))
                aZ[k] = np.abs(solve(M.T, C.T).T)
            except np.linalg.LinAlgError:
                pass
        return aX, aZ

    def lam_min(self, w: float) -> float:
        Hs, _ = self.herm(np.array([w]))
        if not np.all(np.isfinite(Hs)):
            return float("nan")
        return float(np.linalg.eigvalsh(Hs)[0, 0])


def pencil_candidates(ss: StateSpace, T: np.ndarray | None = None, Tinv: np.ndarray | None = None) -> np.ndarray:
    """Positive w with det H(w) = 0 (candidates only), from the even pencil M - s N.

    M = [[0, A, B], [A^T, 0, A^T C^T], [B^T, C A, CB + B^T C^T]], N = [[0, I, 0], [-I, 0, 0], [0, 0, 0]],
    built in the given (well-conditioned) coordinates and with frequency normalized by ||A||.
    """
    from scipy.linalg import eig

    A, B, C = ss.A, ss.B, ss.C
    if T is not None:
        A, B, C = Tinv @ A @ T, Tinv @ B, C @ T
    n, m = A.shape[0], B.shape[1]
    w0 = max(np.max(np.abs(np.linalg.eigvals(A))), 1e-300) if n else 1.0
    # divide the pencil by w0 (s = w0 * s_hat) and scale the third block row/column by sigma
    # (a congruence: eigenvalues unchanged) so that all blocks are of comparable size
    As = A / w0
    nb, nc = max(np.linalg.norm(B), 1e-300), max(np.linalg.norm(C), 1e-300)
    sigma = np.sqrt(w0 / (nb * nc))
    Z = np.zeros
    M = np.block([[Z((n, n)), As, B * (sigma / w0)],
                  [As.T, Z((n, n)), As.T @ C.T * sigma],
                  [B.T * (sigma / w0), C @ As * sigma, (C @ B + B.T @ C.T) * (sigma ** 2 / w0)]])
    N = np.block([[Z((n, n)), np.eye(n), Z((n, m))],
                  [-np.eye(n), Z((n, n)), Z((n, m))],
                  [Z((m, 2 * n + m))]])
    try:
        ev = eig(M, N, right=False, homogeneous_eigvals=False)
    except Exception:  # noqa: BLE001 - a failed QZ only removes candidates; the safety net remains
        return np.empty(0)
    ev = ev[np.isfinite(ev)]
    ev = ev[np.abs(ev) > 1e-10]
    # eig() puts exact imaginary eigenvalues off the axis by up to ~1e-3 relative: keep generously
    ev = ev[np.abs(ev.real) <= 0.2 * np.abs(ev) + 1e-8]
    return np.unique(np.abs(ev.imag[np.abs(ev.imag) > 0]) * w0)


@dataclass(frozen=True)
class BandScan:
    bands: tuple[ViolationBand, ...]
    crossings: tuple[float, ...]  # refined sign-change frequencies
    min_lambda_interior: float  # min over evaluated points of lambda_min / scale (SNI test)
    touching: tuple[float, ...]  # candidates where lambda_min ~ 0 without sign change
    evaluations: int
    omega_eval: np.ndarray
    lam_min_eval: np.ndarray
    tol_eval: np.ndarray  # evaluation error + the data's round-off radius
    undecided: tuple[str, ...] = ()  # negative values within the data's round-off radius
    # the Markov terms' radius (:func:`markov_radius`), added to tol_eval where a violation is decided;
    # not for strictness, which the Markov checks decide above the poles
    markov_eval: np.ndarray | None = None


CERT_PER_DECADE = 40  # grid density where only the certified evaluation decides (see scan_bands)
CERT_MAX_POINTS = 4000  # at most this many such extra points per plant
MP_MAX_STATES = 60  # 40-digit re-evaluation cost grows as n^3
MP_MAX_POINTS = 8


def _lam_min_of_mp(G) -> float:
    """lambda_min of j(G - G^*) for an mpmath matrix G, at the working precision."""
    import mpmath as mp

    p = G.rows
    H = mp.matrix(p, p)
    for a in range(p):
        for b in range(p):
            H[a, b] = mp.mpc(0, 1) * (G[a, b] - mp.conj(G[b, a]))
    ev = mp.eighe(H, eigvals_only=True)
    return float(min(ev[i] for i in range(p)))


def lam_min_mp(ss: StateSpace, w: float, dps: int = 40) -> tuple[float, float]:
    """(lambda_min of j(G - G^*) at w, the size ||C|| ||X|| + ||D|| it is relative to), with G
    and the Hermitian part formed in ``dps``-digit arithmetic from the given matrices: the sign of
    the data themselves, free of double-precision round-off."""
    import mpmath as mp

    with mp.workdps(dps):
        M = mp.mpc(0, w) * mp.eye(ss.n_states) - mp.matrix(ss.A.tolist())
        X = mp.lu_solve(M, mp.matrix(ss.B.tolist())) if ss.n_inputs == 1 else None
        if X is None:
            X = mp.matrix(ss.n_states, ss.n_inputs)
            for k in range(ss.n_inputs):
                x = mp.lu_solve(M, mp.matrix(ss.B[:, k].tolist()))
                for i in range(ss.n_states):
                    X[i, k] = x[i]
        lam = _lam_min_of_mp(mp.matrix(ss.C.tolist()) * X + mp.matrix(ss.D.tolist()))
        scale = float(mp.norm(X)) * float(np.linalg.norm(ss.C)) + float(np.linalg.norm(ss.D))
    return lam, scale


WITNESS_MULTIPLE = 4.0  # a violation decides not_ni only beyond this multiple of its radius
WITNESS_MAX_BANDS = 8  # bands whose witness is re-evaluated in 40 digits (each costs an O(n^3) mp solve)


def witness_mp(ss: StateSpace, w: float, dps: int = 40) -> tuple[float, float]:
    """(lambda_min of j(G - G^*) at w, the data's radius there), both from ``dps``-digit solves with
    the given matrices: the value is the data's own (free of double round-off) and the radius is
    2 || eps (|C||X| + |Z||A||X| + |Z||B|) + skew eps|D| ||_2 with the exact X and Z (a double solve
    of a realization with cond 1e16 can get X and Z, and so the radius, wrong by orders of magnitude)."""
    import mpmath as mp

    n, p, m = ss.n_states, ss.n_outputs, ss.n_inputs
    with mp.workdps(dps):
        M = mp.mpc(0, w) * mp.eye(n) - mp.matrix(ss.A.tolist())
        Mi = mp.inverse(M)
        X = Mi * mp.matrix(ss.B.tolist())
        Z = mp.matrix(ss.C.tolist()) * Mi
        lam = _lam_min_of_mp(mp.matrix(ss.C.tolist()) * X + mp.matrix(ss.D.tolist()))
        aX = np.array([[float(abs(X[i, j])) for j in range(m)] for i in range(n)])
        aZ = np.array([[float(abs(Z[i, j])) for j in range(n)] for i in range(p)])
    aD = _EPS * np.abs(ss.D)
    aD = (aD + aD.T) * (1 - np.eye(p))
    E = _EPS * (np.abs(ss.C) @ aX + aZ @ np.abs(ss.A) @ aX + aZ @ np.abs(ss.B)) + aD
    return lam, 2.0 * float(np.linalg.norm(E, 2))


def _confirmed_negative(ss: StateSpace, om: np.ndarray, fmin: np.ndarray, tol: np.ndarray,
                        ev: "Evaluator | None" = None, rd: np.ndarray | None = None) -> np.ndarray:
    """Points where lambda_min is negative but inside the double-precision round-off level, re-decided
    in 40-digit arithmetic (a violation of relative size 1e-11 is real for exact data, yet below the
    estimated floor kappa eps ||C|| ||X||, kappa = 100 n). Only the most negative few are re-evaluated; a confirmed one is
    marked, and the band it starts is then refined as usual. Without mpmath nothing is marked."""
    out = np.zeros(om.size, bool)
    idx = np.where((fmin < 0) & (fmin >= -tol))[0]
    if idx.size and ev is not None and ev.alt is not None:
        # cost filter only: round-off noise rarely has the same sign and size in both coordinates
        la = ev.alt.lam(om[idx])[0][:, 0]
        idx = idx[(la < 0) & (np.abs(la - fmin[idx]) <= 0.25 * np.abs(fmin[idx]))]
    if idx.size == 0 or ss.n_states > MP_MAX_STATES:
        return out
    try:
        import mpmath  # noqa: F401
    except ImportError:
        return out
    for i in idx[np.argsort(fmin[idx] / tol[idx])][:MP_MAX_POINTS]:
        v, scale = lam_min_mp(ss, float(om[i]))
        # the 40-digit value is exact for the binary data; it counts as a violation only beyond
        # what rounding the data themselves (entries moved by ~eps of their magnitude) can move
        if v < -(rd[i] if rd is not None else 8.0 * _EPS * scale):
            out[i] = True
    return out


def _no_witness(given: StateSpace, om, fmin, tol, rd, mk, w_at: float, worst: float, markov, k: int) -> str:
    """Why a band of points below their radius decides nothing ("" when it does).

    The witness rule: a band is a violation only if some point of it is below -WITNESS_MULTIPLE x its
    radius, evaluated again in 40 digits on the data as given (value and radius, :func:`witness_mp`)
    plus the Markov radius above the poles. The points tried: the refined worst and the point most
    negative relative to its radius. Above MP_MAX_STATES states (or past WITNESS_MAX_BANDS bands) the
    double value must exceed the multiple of its radius plus the evaluation error."""
    cand = [(float(w_at), float(worst), float(np.interp(w_at, om, rd)), float(np.interp(w_at, om, tol)))]
    q = int(np.argmin(fmin / np.maximum(tol + rd, 1e-300)))
    cand.append((float(om[q]), float(fmin[q]), float(rd[q]), float(tol[q])))
    use_mp = given.n_states <= MP_MAX_STATES and k < WITNESS_MAX_BANDS
    if use_mp:
        try:
            import mpmath  # noqa: F401
        except ImportError:
            use_mp = False
    best = None
    for w, f, r, t in cand:
        if use_mp:
            v, r0 = witness_mp(given, w)
            r = r0 + float(markov_radius(np.array([w]), markov)[0])
            ok = v < -WITNESS_MULTIPLE * r
        else:
            v = f
            ok = f < -(t + WITNESS_MULTIPLE * r)
        if ok:
            return ""
        if best is None or v / max(r, 1e-300) < best[1] / max(best[2], 1e-300):
            best = (w, v, r)
    w, v, r = best
    how = "40-digit" if use_mp else "double"
    return (f"lambda_min(j(G - G*)) = {v:.3g} at {w:.6g} rad/s ({how} evaluation of the data as given) is not below "
            f"-{WITNESS_MULTIPLE:g} x its radius {r:.2g}: no witness of a violation")


def _refine_root(ev: Evaluator, a: float, b: float) -> float:
    """Zero of lambda_min between a and b (brentq in log w: brackets span decades).

    If round-off leaves no strict sign change at the ends, the end nearer to zero is returned.
    """
    from scipy.optimize import brentq

    ua, ub = np.log(a), np.log(b)

    def f(u: float) -> float:
        v = ev.lam_min(float(np.exp(u)))
        if not np.isfinite(v):  # exactly on a lossless pole: step off it
            v = ev.lam_min(float(np.exp(u)) * (1 + 1e-9))
        return v if np.isfinite(v) else 0.0

    fa, fb = f(ua), f(ub)
    if fa == 0.0:
        return float(np.exp(ua))
    if fb == 0.0:
        return float(np.exp(ub))
    if fa * fb > 0:
        return float(np.exp(ua if abs(fa) < abs(fb) else ub))
    return float(np.exp(brentq(f, ua, ub, xtol=1e-15, rtol=4 * _EPS, maxiter=200)))


EDGE_RTOL = 1e-7  # an edge is reported as a number only if the data decide it to this relative accuracy


def markov_radius(omega: np.ndarray, markov: tuple[float, tuple[float, ...]] | None) -> np.ndarray:
    """The uncertainty of H(w) that the Markov terms carry above the poles: sum_k r_k / w^(k+1).

    ``markov`` = (w_top, (r_0, r_1, r_2)), the radii of CB + B^T C^T, CAB - (CAB)^T and
    CA^2B + (CA^2B)^T; for w >= w_top (a decade above the largest pole) H(w) = sum_k H_k / w^(k+1), so each term's
    radius enters with its power of w (a computed CB + B^T C^T of -4e-16 next to a radius of 1e-13
    decides nothing about the sign of H at 1e8 rad/s). Zero below w_top, or without ``markov``."""
    omega = np.atleast_1d(np.asarray(omega, float))
    if markov is None:
        return np.zeros(omega.size)
    w_top, radii = markov
    wp = np.where(omega >= w_top, np.maximum(omega, 1e-300), np.inf)
    return sum(r / wp ** (k + 1) for k, r in enumerate(radii))


def _edge_decided(ev: Evaluator, w: float, inside: float, markov=None) -> bool:
    """Is the sign of lambda_min decided on both sides of the edge w, 1e-7 relative away (or a
    tenth of the way to ``inside``, a point in the band, for a very narrow band)?"""
    d = min(EDGE_RTOL, 0.1 * abs(inside - w) / w)
    pts = np.array([w * (1 - d), w * (1 + d)])
    f = np.array([ev.lam_min(float(x)) for x in pts])
    evd = ev.alt if ev.alt is not None else ev
    # the data's round-off, plus the measured disagreement of the two evaluations (not the floor
    # kappa eps ||C|| ||X||, an estimate far above the actual error)
    err = np.abs(f - np.array([evd.lam_min(float(x)) for x in pts])) if ev.alt is not None else 0.0
    big = np.abs(f) > evd.data_radius(pts) + markov_radius(pts, markov) + 8.0 * err
    return bool(np.all(big) and f[0] * f[1] < 0)


class _CertifiedView:
    """lambda_min from :meth:`Evaluator.certified` of the given data, for the root finder and the
    worst-point search where the modal evaluation cannot decide (its error is normwise)."""

    alt = None

    def __init__(self, ev: Evaluator):
        self.ev = ev

    def lam_min(self, w: float) -> float:
        return self.ev.lam_min_certified(w)[0]


def _edge_decided_certified(evd: Evaluator, w: float, inside: float, markov=None) -> bool:
    """:func:`_edge_decided` with the certified evaluation: the sign 1e-7 relative on both sides of w
    is beyond the evaluation's error bound plus the data radius (plus the Markov radius)."""
    d = min(EDGE_RTOL, 0.1 * abs(inside - w) / w)
    pts = np.array([w * (1 - d), w * (1 + d)])
    lam, err, rd = evd.certified(pts)
    f = lam[:, 0]
    big = np.abs(f) > err + rd + markov_radius(pts, markov)
    return bool(np.all(big) and f[0] * f[1] < 0)


def _refine_worst(ev: Evaluator, a: float, b: float, w: float) -> tuple[float, float]:
    from scipy.optimize import minimize_scalar

    if not (a < w < b):
        return w, ev.lam_min(w)
    res = minimize_scalar(lambda u: ev.lam_min(float(np.exp(u))), bounds=(np.log(a), np.log(b)),
                          method="bounded", options={"xatol": 1e-10})
    wr = float(np.exp(res.x))
    fr = ev.lam_min(wr)
    f0 = ev.lam_min(w)
    return (wr, fr) if fr < f0 else (w, f0)


def _edge(ev: Evaluator, view: _CertifiedView, cert: np.ndarray, om: np.ndarray, q: int, inside: float,
          markov) -> float | None:
    """The sign change between om[q] and om[q + 1], refined, or None when the data do not decide it.

    Refined with the evaluation that decided the two points: the modal one (as before), or the
    certified one in the given coordinates where either point needed it (the modal error is normwise
    and hides values far below eps ||G||)."""
    if cert[q] or cert[q + 1]:
        w = _refine_root(view, om[q], om[q + 1])
        return float(w) if _edge_decided_certified(view.ev, w, inside, markov) else None
    w = _refine_root(ev, om[q], om[q + 1])
    return float(w) if _edge_decided(ev, w, inside, markov) else None


def scan_bands(ss: StateSpace, poles: np.ndarray, candidates: np.ndarray, *, per_decade: int = 4,
               alt: StateSpace | None = None, ends: tuple[bool, bool] = (False, False),
               markov: tuple[float, tuple[float, ...]] | None = None, witness: bool = False) -> BandScan:
    """Find every band where lambda_min(H(w)) < -round-off, with refined edges.

    The test points are the candidates, the mode frequencies (and +-zeta around damped ones), a
    safety net of ``per_decade`` points per decade, and the geometric midpoints between all of
    them, so each candidate interval is sampled inside. ``ends`` = (j(G - G*) < 0 as w -> 0,
    as w -> inf) from the structural checks: a band that reaches an end within round-off then
    extends to it exactly. ``markov`` = (w_top, Markov radii) adds :func:`markov_radius` to the
    radius of every point. With ``witness`` a band is a violation only if its worst point, evaluated
    again in 40-digit arithmetic on the data as given, is below -WITNESS_MULTIPLE x its radius (up to
    MP_MAX_STATES states; above, the double value beyond the evaluation error); otherwise it is
    reported as undecided.
    """
    ev = Evaluator(ss, poles, alt)
    nz = np.abs(poles)[np.abs(poles) > 1e-12 * max(np.max(np.abs(poles), initial=0.0), 1e-300)]
    # pencil eigenvalues ~1e-8 below every pole are the numerically zero ones (the factor w of det)
    floor = 1e-8 * np.min(nz) if nz.size else 0.0
    pos = [c for c in candidates if c > floor]
    scales = np.concatenate([np.asarray(pos, float), nz]) if (pos or nz.size) else np.array([1.0])
    lo_end, hi_end = 1e-3 * np.min(scales), 1e3 * np.max(scales)
    net = np.logspace(np.log10(lo_end), np.log10(hi_end), max(int(per_decade * np.log10(hi_end / lo_end)), 2) + 1)
    pts = [net, np.asarray(pos, float)]
    undamped = []
    for lam in poles:
        w = abs(lam.imag)
        if w <= 0:
            continue
        z = -lam.real / abs(lam)
        if z > 1e-12:
            pts.append(np.array([w, w * (1 - min(z, 0.5)), w * (1 + min(z, 0.5))]))
        else:
            undamped.append(w)
    pts = np.unique(np.concatenate(pts))
    pts = pts[(pts >= lo_end) & (pts <= hi_end)]
    mids = np.sqrt(pts[:-1] * pts[1:])
    om = np.unique(np.concatenate([pts, mids]))
    for w in undamped:  # never sample on an imaginary-axis pole
        om = om[np.abs(om - w) > 1e-7 * w]
    lamv, tol = ev.lam(om)
    fmin = lamv[:, 0]
    ok = np.isfinite(fmin)
    om, fmin, tol, lamv = om[ok], fmin[ok], tol[ok], lamv[ok]
    # the data's own round-off (entries known to eps of their magnitude), in the given coordinates
    evd = ev.alt if ev.alt is not None else ev
    rd = evd.data_radius(om)
    rd = np.where(np.isfinite(rd), rd, np.abs(fmin) + tol)
    mk = markov_radius(om, markov)
    rd = rd + mk
    total = tol + rd
    # where the modal (normwise accurate) value decides nothing, the certified evaluation in the given
    # coordinates (componentwise, with an a posteriori error bound) may: a point it decides takes its
    # value and radii. Not where every pole is lossless (j(G - G*) vanishes identically there).
    cert = np.zeros(om.size, bool)
    und = np.abs(fmin) <= total
    if np.any(und) and np.any(np.abs(poles.real) > 0):
        lc, ec, rc = evd.certified(om[und])
        rc = rc + mk[und]
        dec = np.isfinite(lc[:, 0]) & (np.abs(lc[:, 0]) > ec + rc)
        idx = np.where(und)[0][dec]
        fmin[idx], lamv[idx], tol[idx], rd[idx] = lc[dec, 0], lc[dec], ec[dec], rc[dec]
        cert[idx] = True
        # where the modal evaluation decides nothing, the pencil candidates (formed at the same
        # normwise round-off) cannot be trusted to mark every sign change either: there the grid is
        # made dense on its own, CERT_PER_DECADE points per decade, all evaluated the certified way
        extra = []
        for i, j in true_runs(und):
            a, b = om[max(i - 1, 0)], om[min(j + 1, om.size - 1)]
            if b > a:
                extra.append(np.logspace(np.log10(a), np.log10(b), int(CERT_PER_DECADE * np.log10(b / a)) + 2)[1:-1])
        wx = np.concatenate(extra) if extra else np.empty(0)
        for w in undamped:
            wx = wx[np.abs(wx - w) > 1e-7 * w]
        wx = np.setdiff1d(wx[:CERT_MAX_POINTS], om)
        if wx.size:
            lx, ex, rx = evd.certified(wx)
            rx = rx + markov_radius(wx, markov)
            fin = np.isfinite(lx[:, 0])
            wx, lx, ex, rx = wx[fin], lx[fin], ex[fin], rx[fin]
            order = np.argsort(np.concatenate([om, wx]), kind="stable")
            om = np.concatenate([om, wx])[order]
            fmin = np.concatenate([fmin, lx[:, 0]])[order]
            lamv = np.concatenate([lamv, lx])[order]
            tol = np.concatenate([tol, ex])[order]
            rd = np.concatenate([rd, rx])[order]
            mk = np.concatenate([mk, markov_radius(wx, markov)])[order]
            cert = np.concatenate([cert, np.ones(wx.size, bool)])[order]
        total = tol + rd
    view = _CertifiedView(evd)
    neg = fmin < -total
    near_origin = np.abs(poles) <= 1e-12 * max(np.max(np.abs(poles), initial=0.0), 1e-300)
    if not undamped and not np.any(near_origin):
        # with lossless modes j(G - G*) vanishes identically in exact arithmetic wherever only they
        # act, so round-off-level values there are noise of the data's rounding: not adjudicated
        neg |= _confirmed_negative(alt if alt is not None else ss, om, fmin, tol, ev, rd)
    # negative beyond the evaluation's error but not beyond what rounding the entries can move
    # (only values comparable to that radius: far smaller ones are the rounding noise of an exact 0,
    # as next to lossless modes and origin poles, where j(G - G*) vanishes identically)
    # (a value inside the Markov terms' radius is decided by those terms, not here)
    weak = (fmin < -tol) & ~neg & (-fmin > 0.1 * rd) & (-fmin > mk)
    undecided = []
    for i, j in true_runs(weak):
        k = i + int(np.argmin(fmin[i:j + 1]))
        undecided.append(f"lambda_min(j(G - G*)) = {fmin[k]:.3g} at {om[k]:.6g} rad/s is negative but within the "
                         f"round-off radius {total[k]:.2g} of the data (entries known to eps of their magnitude)")
    posc = fmin > total  # confidently positive
    bands, crossings = [], []
    K = om.size
    dc_negative, tail_negative = ends
    # a band is a run of non-positive values holding at least one confident violation; its edges
    # are the sign changes at the run's ends (values inside the run may be round-off-level)
    for i, j in true_runs(fmin <= 0):
        if not np.any(neg[i:j + 1]):
            continue
        lo_lim = hi_lim = False
        k = i + int(np.argmin(fmin[i:j + 1]))
        inside = om[k]
        if i == 0 or (dc_negative and not np.any(posc[:i])):
            lo = 0.0  # down to DC: decided by the w -> 0 terms (or the grid's first point)
            lo_lim = i > 0 and not dc_negative
        else:
            lo = _edge(ev, view, cert, om, i - 1, inside, markov)
            if lo is not None:
                crossings.append(lo)
            else:
                lo_lim = True
        if j == K - 1 or (tail_negative and not np.any(posc[j + 1:])):
            hi = None  # to infinity: decided by the w -> inf (Markov) terms
        else:
            hi = _edge(ev, view, cert, om, j, inside, markov)
            if hi is not None:
                crossings.append(hi)
            else:
                hi_lim = True
        ip = next((q for q in range(i - 1, -1, -1) if posc[q]), None)
        jp = next((q for q in range(j + 1, K) if posc[q]), None)
        a = om[max(k - 1, 0)]
        b = om[min(k + 1, K - 1)]
        w_at, worst = _refine_worst(view if cert[k] else ev, a, b, om[k]) if 0 < k < K - 1 else (om[k], fmin[k])
        if witness:
            why = _no_witness(alt if alt is not None else ss, om[i:j + 1], fmin[i:j + 1], tol[i:j + 1],
                              rd[i:j + 1], mk[i:j + 1], w_at, worst, markov, len(bands))
            if why:
                undecided.append(why)
                continue
        notes = []
        for lim, q, qp, name in ((lo_lim, i - 1, ip, "lower"), (hi_lim, j + 1, jp, "upper")):
            if lim and 0 <= q < K:  # the undecided stretch next to the band: not part of it
                far = f"{om[qp]:.6g} rad/s" if qp is not None else "the end of the test grid (no decided point)"
                notes.append(f"{name} edge undecided between {om[j if name == 'upper' else i]:.6g} rad/s and {far}: "
                             f"lambda_min = {fmin[q]:.3g} at {om[q]:.6g} rad/s is within its radius {total[q]:.2g}")
        bands.append(ViolationBand(lo, None if hi is None else float(hi), float(worst), float(w_at), "",
                                   roundoff_note="; ".join(notes),
                                   edge_limited_by_roundoff=lo_lim or hi_lim,
                                   lo_bound_rad_s=float(om[ip]) if lo_lim and ip is not None else None,
                                   hi_bound_rad_s=float(om[jp]) if hi_lim and jp is not None else None))
    # SNI: interior minimum relative to the size of H; and candidates where H is singular
    sizes = np.maximum(np.abs(lamv).max(axis=1), 1e-300)
    rel = fmin / sizes
    touching = []
    inner = [c for c in pos if (0.1 * np.min(nz) if nz.size else 0) <= c <= (10 * np.max(nz) if nz.size else np.inf)]
    if inner:
        lp, tp = ev.lam(np.asarray(inner, float))
        for w, l0, t0 in zip(inner, lp[:, 0], tp):
            if any(abs(w - u) <= 1e-7 * u for u in undamped):
                continue  # on a lossless pole: H is not defined there
            if abs(l0) <= t0 and all(abs(w - c) > 1e-6 * w for c in crossings):
                touching.append(float(w))
    return BandScan(tuple(bands), tuple(sorted(crossings)), float(np.min(rel)) if rel.size else 0.0,
                    tuple(touching), ev.calls, om, fmin, total - mk, tuple(undecided), mk)
