"""The NI-lemma LMI (Xiong, Petersen, Lanzon 2010), solved with cvxpy + Clarabel in scaled
coordinates and checked independently afterwards.

Find Y = Y^T > 0 with A Y + Y A^T <= 0 and B + A Y C^T = 0. In the coordinates of
:func:`higs_cli.ni.scaling.modal_coordinates` (x = T z) the unknown is Yh = T^-1 Y T^-T, which is
of order one; the Lyapunov block is congruence-scaled by |lambda|^-1/2 and each row of the equality
is divided by its size. The Y returned is mapped back, Y = T Yh T^T, and every residual is computed
from it in the original coordinates: the solver's status decides nothing.

For poles at the origin (det A = 0) the generalized form is used: F(s) = s (G(s) - D) = (A, B, CA, CB)
is positive real with storage P >= 0 (Mabrok, Kallapur, Petersen, Lanzon 2014):
[[P A + A^T P, P B - A^T C^T], [B^T P - C A, -(CB + B^T C^T)]] <= 0.
"""

from __future__ import annotations

import time

import numpy as np

from higs_cli.ni.result import Certificate
from higs_cli.ni.scaling import Coordinates
from higs_cli.plant import StateSpace

_EPS = np.finfo(float).eps
# acceptance of a returned certificate (solver accuracy ~1e-8): the certificate then proves NI of
# (A, -A Y C^T, C), which differs from B by ``rel_residual``; reported, never hidden
REL_RESIDUAL_MAX = 1e-4
# A Y + Y A^T <= 0 must hold to the round-off of forming it (relative to ||A|| ||Y||), not to the
# solver's accuracy: a max eigenvalue of +1e-7 ||A|| ||Y|| is a certificate for another plant.
# Measured on the library: verified certificates have max eig <= 3e-15 ||A|| ||Y||.
LYAP_KAPPA = 100.0


def lyap_max(n: int) -> float:
    """Acceptance level of max eig(A Y + Y A^T) (and of the positive-real LMI), relative."""
    return LYAP_KAPPA * max(n, 1) * _EPS


def _solve(prob) -> str:
    import warnings

    import cvxpy as cp

    try:
        with warnings.catch_warnings():  # "may be inaccurate": the status is reported, Y is checked anyway
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(solver=cp.CLARABEL, tol_feas=1e-9, tol_gap_abs=1e-9, tol_gap_rel=1e-9)
    except cp.error.SolverError as exc:
        return f"solver error: {exc}"
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as exc:  # noqa: BLE001 - Clarabel can panic (pyo3 PanicException is a BaseException)
        return f"solver failure: {type(exc).__name__}: {str(exc)[:80]}"
    return str(prob.status)


def _block_rows(M: np.ndarray, blocks) -> np.ndarray:
    """Norm of each mode's block of rows, per row (to normalize equality rows by mode)."""
    r = np.ones(M.shape[0])
    for blk in blocks:
        idx = list(blk)
        r[idx] = max(np.linalg.norm(M[idx]), 1e-300)
    return r


def sym_basis(n: int):
    """Sparse P (n^2 x n(n+1)/2) with vec(Y) = P y (column-major vec) for symmetric Y."""
    import scipy.sparse as sp

    iu = np.triu_indices(n)
    k = np.arange(iu[0].size)
    rows = np.concatenate([iu[0] + iu[1] * n, iu[1] + iu[0] * n])
    cols = np.concatenate([k, k])
    P = sp.coo_matrix((np.ones(rows.size), (rows, cols)), shape=(n * n, k.size)).tocsr()
    P.data[:] = 1.0  # diagonal entries were added twice
    return P


def _mat(cp, M, y, shape):
    return cp.reshape(M @ y, shape, order="F")


def _independent_rows(M: np.ndarray, b: np.ndarray):
    """An equivalent full-row-rank system (a subset of the rows, so it stays sparse).

    B^T P B is symmetric, so P B = A^T C^T has redundant rows, and a rank-deficient equality
    block makes the interior-point KKT system singular.
    """
    import scipy.sparse as sp
    from scipy.linalg import qr

    if M.shape[0] == 0:
        return sp.csr_matrix(M), b
    _, Rm, piv = qr(M.T, mode="economic", pivoting=True)
    d = np.abs(np.diag(Rm))
    r = int(np.sum(d > 1e-10 * max(d[0], 1e-300)))
    keep = np.sort(piv[:r])
    return sp.csr_matrix(M[keep]), b[keep]


def _null_split(Q: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """(range basis R, null basis N) of the symmetric Q, null = |eig| <= round-off."""
    qe, qv = np.linalg.eigh(Q)
    null = np.abs(qe) <= 1e3 * _EPS * max(scale, 1e-300)
    return qv[:, ~null], qv[:, null]


def pr_problem(Ah, Bh, Ch, mags, blocks, *, margin: float = 0.0, hurwitz: bool = False):
    """Positive-real LMI of F = (A, B, CA, CB) in scaled coordinates, facially reduced.

    [[P A + A^T P, P B - A^T C^T], [B^T P - C A, -Q]] <= 0 with Q = CB + B^T C^T. On null(Q) = N the
    off-diagonal block must vanish: (P B - A^T C^T) N = 0 is imposed as an equality and the LMI is
    kept on the range R of Q only. For relative-degree-2 plants (Q = 0) what remains,
    P A + A^T P <= 0, has an interior when the plant is damped.
    Returns (problem, function -> Ph, y variable).
    """
    import cvxpy as cp
    import scipy.sparse as sp

    n, m = Bh.shape
    Pb = sym_basis(n)
    y = cp.Variable(Pb.shape[1])
    s = 1.0 / np.sqrt(mags)
    I = sp.identity(n, format="csr")
    Asp = sp.csr_matrix(Ah)
    SS = sp.diags(np.kron(s, s))
    ML = SS @ (sp.kron(Asp.T, I) + sp.kron(I, Asp.T)) @ Pb  # vec(S (P A + A^T P) S)
    Q = Ch @ Bh + Bh.T @ Ch.T
    R, N = _null_split(Q, np.linalg.norm(Ch) * np.linalg.norm(Bh))
    ACt = Ah.T @ Ch.T
    cons = []
    if N.shape[1]:
        # vec(P B N) = ((B N)^T kron I) vec(P); rows normalized by the mode's size
        BN, AN = Bh @ N, ACt @ N
        # (BN)^T P (BN) is symmetric, so k(k-1)/2 of these equations are redundant, and a
        # rank-deficient equality block makes the interior-point KKT system singular. Split the
        # rows with an orthogonal basis [U1 U2] of R^n, U1 spanning range(BN): keep all of
        # U2^T (P B N - A^T C^T N) = 0 and only the upper triangle of (BN)^T (P B N - A^T C^T N) = 0.
        k = N.shape[1]
        Uf, sv, _ = np.linalg.svd(BN, full_matrices=True)
        r = int(np.sum(sv > 1e3 * _EPS * max(sv[0], 1e-300))) if sv.size else 0
        Mfull = sp.csr_matrix(np.kron(BN.T, np.eye(n))) @ Pb  # vec(P B N), column-major
        bfull = np.ravel(AN, order="F")
        if r == k:
            L2 = np.kron(np.eye(k), Uf[:, k:].T)  # vec(U2^T X)
            iu = np.triu_indices(k)
            L1 = np.kron(np.eye(k), BN.T)[iu[0] + iu[1] * k]  # upper triangle of vec((BN)^T X)
            Lrows = np.vstack([L2, L1])
            Me = sp.csr_matrix(Lrows) @ Mfull
            be = Lrows @ bfull
        else:
            Me, be = _independent_rows(Mfull.toarray(), bfull)
        scale_r = np.maximum(np.abs(Me).max(axis=1).toarray().ravel(), 1e-300)
        cons.append(sp.diags(1.0 / scale_r) @ Me @ y == be / scale_r)
    Lyap = _mat(cp, ML, y, (n, n))
    Lyap = (Lyap + Lyap.T) / 2 + margin * np.eye(n)
    if R.shape[1]:
        r = R.shape[1]
        BR, AR = Bh @ R, ACt @ R
        na, nb = np.linalg.norm(s[:, None] * AR), np.linalg.norm(s[:, None] * BR)
        # A^T C^T R can vanish (e.g. G = 1/s, A = 0): then scale by the P B R term instead
        c = 1.0 / (na if na > 1e-12 * nb else max(nb, np.sqrt(np.linalg.norm(Q)), 1e-150))
        Mo = sp.diags(np.tile(s * c, r)) @ sp.csr_matrix(np.kron(BR.T, np.eye(n))) @ Pb
        off = _mat(cp, Mo, y, (n, r)) - (s[:, None] * AR) * c
        QR = R.T @ Q @ R
        cons.append(cp.bmat([[Lyap, off], [off.T, -QR * c ** 2]]) << 0)
    else:
        cons.append(Lyap << 0)
    Ph = _mat(cp, Pb, y, (n, n))
    # zero objective: the interior-point method then returns a point near the analytic centre,
    # which converges in far fewer iterations than maximizing a margin on this thin set
    if not hurwitz:  # for Hurwitz A, P A + A^T P <= 0 already implies P >= 0 (Lyapunov): half the cones
        cons += [(Ph + Ph.T) / 2 >> 0]
    return cp.Problem(cp.Minimize(0), cons), (lambda: (Pb @ y.value).reshape((n, n), order="F")), y


def xiong_problem(Ah, Bh, Ch, mags, blocks, *, B_free=None, box=None, margin: float = 0.0):
    """Xiong-form LMI in scaled coordinates: Y >= t I, S (A Y + Y A^T) S <= -margin I, B + A Y C^T = 0.

    Used when CB + B^T C^T > 0 (then it has an interior) and, with ``B_free``/``box`` (a cvxpy
    expression added to B and its constraints), by :mod:`higs_cli.ni.precision`, where B moves
    inside its precision box. Returns (problem, function -> Yh, y variable).
    """
    import cvxpy as cp
    import scipy.sparse as sp

    n, m = Bh.shape
    Pb = sym_basis(n)
    y = cp.Variable(Pb.shape[1])
    t = cp.Variable()
    s = 1.0 / np.sqrt(mags)
    I = sp.identity(n, format="csr")
    Asp = sp.csr_matrix(Ah)
    ML = sp.diags(np.kron(s, s)) @ (sp.kron(I, Asp) + sp.kron(Asp, I)) @ Pb
    Lyap = _mat(cp, ML, y, (n, n))
    rows = _block_rows(Bh, blocks)
    ME = (sp.diags(np.tile(1.0 / rows, m)) @ sp.csr_matrix(np.kron(Ch, Ah)) @ Pb).toarray()
    Bt = Bh if B_free is None else Bh + B_free
    bvec = cp.vec(Bt / rows[:, None], order="F")
    if B_free is None:
        ME, bv = _independent_rows(ME, np.ravel(Bh / rows[:, None], order="F"))
        E = bv + ME @ y
    else:
        E = bvec + sp.csr_matrix(ME) @ y
    Yh = _mat(cp, Pb, y, (n, n))
    cons = [(Yh + Yh.T) / 2 >> t * np.eye(n), (Lyap + Lyap.T) / 2 << -margin * np.eye(n), E == 0, t <= 1]
    if box is not None:
        cons += box
    return cp.Problem(cp.Maximize(t), cons), (lambda: (Pb @ y.value).reshape((n, n), order="F")), y


def residuals(ss: StateSpace, Y: np.ndarray) -> tuple[float, float, float, float, float]:
    """(min eig Y, max eig Y, max eig(AY + YA^T), ||A|| ||Y||, ||B + AYC^T|| / ||B||)."""
    A, B, C = ss.A, ss.B, ss.C
    Y = 0.5 * (Y + Y.T)
    ey = np.linalg.eigvalsh(Y)
    L = A @ Y + Y @ A.T
    el = np.linalg.eigvalsh(0.5 * (L + L.T))
    scale = float(np.linalg.norm(A, 2) * max(np.linalg.norm(Y, 2), 1e-300))
    rel = float(np.linalg.norm(B + A @ Y @ C.T) / max(np.linalg.norm(B), 1e-300))
    return float(ey[0]), float(ey[-1]), float(el[-1]), scale, rel


def _nan_cert(n: int, status: str, form: str, kind: str, dt: float) -> Certificate:
    nan = float("nan")
    return Certificate(np.full((n, n), nan), nan, nan, nan, nan, nan, False, status, form, kind, dt)


def xiong_from_Y(ss: StateSpace, Y: np.ndarray, Yh: np.ndarray, status: str, kind: str, dt: float) -> Certificate:
    """Independent check of a candidate Y in the original coordinates."""
    Y = 0.5 * (Y + Y.T)
    ey0, ey1, el, scale, rel = residuals(ss, Y)
    # positivity also judged in the scaled coordinates (round-off of the back-transformation)
    yh = np.linalg.eigvalsh(0.5 * (Yh + Yh.T))
    pos = ey0 > 0 and yh[0] > 1e3 * _EPS * yh[-1]
    ok = bool(pos and el <= lyap_max(ss.n_states) * scale and rel <= REL_RESIDUAL_MAX)
    return Certificate(Y, ey0, ey1, el, scale, rel, ok, status, "xiong", kind, dt)


def pr_check(ss: StateSpace, P: np.ndarray) -> tuple[float, float, float, float]:
    """(min eig P, max eig P, max eig K(P), ||K||) for the positive-real LMI K(P) <= 0 of F."""
    A, B, C = ss.A, ss.B, ss.C
    P = 0.5 * (P + P.T)
    K = np.block([[P @ A + A.T @ P, P @ B - A.T @ C.T], [B.T @ P - C @ A, -(C @ B + B.T @ C.T)]])
    ek = np.linalg.eigvalsh(0.5 * (K + K.T))
    ep = np.linalg.eigvalsh(P)
    return float(ep[0]), float(ep[-1]), float(ek[-1]), float(np.linalg.norm(K, 2))


def certify_lmi(ss: StateSpace, co: Coordinates, det_ok: bool | None = None) -> Certificate:
    """NI-lemma certificate for a minimal plant, checked independently.

    1. Positive-real LMI of F in P (facially reduced, always has an interior for damped plants).
    2. If det A != 0: Y = P^-1 is tried as the Xiong certificate (exact when CB + B^T C^T = 0);
       otherwise the Xiong-form LMI is solved directly. The Xiong Y is returned when verified.
    3. Poles at the origin: the generalized certificate P (Mabrok et al. 2014) is returned.
    """
    t0 = time.perf_counter()
    n = ss.n_states
    Ah, Bh, Ch = co.transform(ss.A, ss.B, ss.C)
    if det_ok is None:  # the caller's pole clusters decide it when given (a split origin pole is still 0)
        det_ok = np.min(np.abs(np.linalg.eigvals(ss.A))) > 1e3 * _EPS * max(np.linalg.norm(ss.A, 2), 1e-300)
    Q = ss.C @ ss.B + ss.B.T @ ss.C.T
    q_has_range = np.max(np.abs(np.linalg.eigvalsh(Q)), initial=0.0) > 1e3 * _EPS * np.linalg.norm(ss.C) * np.linalg.norm(ss.B)
    if det_ok and q_has_range:
        # CB + B^T C^T != 0: the Xiong LMI itself has an interior (when Q > 0)
        prob, Yget, y = xiong_problem(Ah, Bh, Ch, co.magnitudes, co.blocks)
        st2 = _solve(prob)
        if y.value is not None:
            Yh = Yget()
            cert = xiong_from_Y(ss, co.T @ Yh @ co.T.T, Yh, st2, co.kind, time.perf_counter() - t0)
            if cert.verified:
                return cert
    hurwitz = bool(np.max(np.linalg.eigvals(ss.A).real) < -1e3 * _EPS * max(np.linalg.norm(ss.A, 2), 1e-300))
    prob, Pget, y = pr_problem(Ah, Bh, Ch, co.magnitudes, co.blocks, hurwitz=hurwitz)
    status = _solve(prob)
    if y.value is None:
        return _nan_cert(n, status, "xiong" if det_ok else "generalized", co.kind, time.perf_counter() - t0)
    Ph = 0.5 * (Pget() + Pget().T)
    if det_ok and np.linalg.eigvalsh(Ph)[0] > 0:
        Yh = np.linalg.inv(Ph)
        return xiong_from_Y(ss, co.T @ Yh @ co.T.T, Yh, f"{status} (Y = P^-1 of the positive-real LMI)", co.kind,
                            time.perf_counter() - t0)
    P = co.Tinv.T @ Ph @ co.Tinv
    ep0, ep1, ek, kn = pr_check(ss, P)
    ok = bool(ep0 >= -1e3 * _EPS * abs(ep1) and ek <= lyap_max(n) * kn)
    return Certificate(P, ep0, ep1, ek, kn, 0.0, ok, status, "generalized", co.kind, time.perf_counter() - t0)
