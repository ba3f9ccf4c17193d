"""General residues with the NI lemma imposed (``method="kyp"``).

With the poles fixed, ``A`` and ``B`` are fixed (one real block per pole, per input column), and
the NI lemma (Xiong, Petersen & Lanzon 2010: Y > 0, A Y + Y A^T <= 0, B + A Y C^T = 0, D = D^T;
with P = Y^-1: A^T P + P A <= 0 and C = -B^T A^-T P) makes
``G(s) = -B^T A^-T P (sI - A)^-1 B + D`` linear in ``(P, D)``, and the
constraints are LMIs: a weighted least-squares fit over ``(P, D)`` is one convex problem, and every
feasible point is an NI model. The solver's ``P`` is then checked independently and repaired
exactly: ``P + t X`` with ``A^T X + X A = -I`` (X > 0 for stable A) lowers every eigenvalue of
``A^T P + P A`` by ``t`` and raises ``P``.
"""

from __future__ import annotations

import numpy as np

from higs_cli.errors import NegativeResult
from higs_cli.fit.vf import VFResult, _real_form, split_poles
from higs_cli.plant import StateSpace
from higs_cli.verdicts import is_ni


def _design(omega: np.ndarray, An: np.ndarray, Bn: np.ndarray) -> np.ndarray:
    """X(s') = (s' I - A)^-1 B at s' = j omega (normalised), shape (nf, n, m)."""
    n = An.shape[0]
    return np.linalg.solve(1j * omega[:, None, None] * np.eye(n)[None] - An[None],
                           np.broadcast_to(Bn, (omega.size,) + Bn.shape))


def fit_kyp(omega: np.ndarray, H: np.ndarray, weight: np.ndarray, vf: VFResult, *, rigid: bool,
            feedthrough: bool = False) -> tuple[StateSpace, list[str]]:
    """NI model with VF's poles and NI-lemma residues; returns (state space, notes)."""
    if rigid:
        raise NegativeResult("kyp fit: the data have a pole at the origin (det A = 0), where the NI lemma form "
                             "C = -B^T A^-T P does not exist; use method modal (it has a rigid-body term)")
    import cvxpy as cp

    nf, p, m = H.shape
    w0 = float(np.sqrt(omega[0] * omega[-1]))
    upper, real = split_poles(vf.poles / w0)
    Ab, bb = _real_form(upper, real)
    N = Ab.shape[0]
    An = np.kron(np.eye(m), Ab)
    Bn = np.kron(np.eye(m), bb[:, None])
    n = An.shape[0]
    X = _design(omega / w0, An, Bn)
    U = -np.linalg.solve(An, Bn)      # G = U^T P X + D
    # diagonal congruence P = S Pt S so that every diagonal entry acts with unit size on the data
    colsz = np.linalg.norm(U) * np.linalg.norm(weight[:, None, None] * X, axis=(0, 2))
    S = 1.0 / np.sqrt(np.maximum(colsz, 1e-300))
    Ut, Xt = S[:, None] * U, S[None, :, None] * X
    # M[(f, i, j), (k, l)] = w_f Ut[k, i] Xt[f, l, j]  (vec(Pt) in column-major order: index k + n l)
    M = np.einsum("ki,flj->fijlk", Ut, Xt).reshape(nf * p * m, n * n) * np.repeat(weight, p * m)[:, None]
    cols = [M]
    if feedthrough:
        E = np.zeros((p * m, m * m))
        for i in range(p):
            for j in range(m):
                E[i * m + j, i + m * j] = 1.0
        cols.append(np.kron(weight[:, None], E))
    Mf = np.concatenate(cols, axis=1)
    Mr = np.concatenate([Mf.real, Mf.imag], axis=0)
    y = (weight[:, None, None] * H).reshape(-1)
    y = np.concatenate([y.real, y.imag])
    Qm, Rm = np.linalg.qr(Mr)
    z = Qm.T @ y
    Pt = cp.Variable((n, n), symmetric=True)
    At = S[:, None] * An / S[None, :]
    parts = [cp.vec(Pt, order="F")]
    Dv = None
    if feedthrough:
        Dv = cp.Variable((m, m), symmetric=True)
        parts.append(cp.vec(Dv, order="F"))
    x = cp.hstack(parts)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(Rm @ x - z)), [Pt >> 0, At.T @ Pt + Pt @ At << 0])
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError:
        pass
    if Pt.value is None:
        raise NegativeResult(f"kyp fit: the solver returned no point ({prob.status}); use method modal")
    P = S[:, None] * np.asarray(Pt.value) * S[None, :]
    P = 0.5 * (P + P.T)
    P, notes = repair(An, P)
    D = np.zeros((p, m)) if Dv is None else 0.5 * (Dv.value + Dv.value.T)
    notes.insert(0, f"kyp: {N} common poles x {m} input(s) = {n} states; C = -B^T A^-T P from the NI lemma "
                    f"(solver status {prob.status})")
    return recertify(An, Bn, U, P, np.asarray(D, float), w0, notes)


def recertify(An: np.ndarray, Bn: np.ndarray, U: np.ndarray, P: np.ndarray, D: np.ndarray, w0: float,
              notes: list[str], rounds: int = 3) -> tuple[StateSpace, list[str]]:
    """Certify the model; while certify finds round-off violations, push P into the interior
    (``P + t X``, t growing tenfold from 1e-9 ||P|| / ||X||) and certify again."""
    from scipy.linalg import solve_continuous_lyapunov

    from higs_cli.ni import certify
    from higs_cli.plant import Plant

    X = solve_continuous_lyapunov(An.T, -np.eye(An.shape[0]))
    X = 0.5 * (X + X.T)
    ss = StateSpace(w0 * An, Bn, w0 * (U.T @ P), D)
    for k in range(rounds):
        if is_ni(certify(Plant(name="kyp", ss=ss)).verdict):
            break
        t = 10.0 ** (k - 9) * np.linalg.norm(P, 2) / np.linalg.norm(X, 2)
        P = P + t * X
        ss = StateSpace(w0 * An, Bn, w0 * (U.T @ P), D)
        notes.append(f"certify found the kyp model not NI (round-off): P + {t:.3g} X, certified again")
    return ss, notes


def repair(A: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Make ``P > 0`` and ``A^T P + P A <= 0`` hold after round-off, by adding multiples of X > 0
    with ``A^T X + X A = -I``. Returns (P, notes with the residuals before and after)."""
    from scipy.linalg import solve_continuous_lyapunov

    Xl = solve_continuous_lyapunov(A.T, -np.eye(A.shape[0]))
    Xl = 0.5 * (Xl + Xl.T)
    lx = float(np.linalg.eigvalsh(Xl)[0])
    scale = max(float(np.linalg.norm(P, 2)), 1e-300)
    lyap = float(np.linalg.eigvalsh(A.T @ P + P @ A)[-1])
    pmin = float(np.linalg.eigvalsh(P)[0])
    t = max(lyap, 0.0) * 1.001
    if pmin - 1e-9 * scale < 0:
        t = max(t, (1e-9 * scale - pmin) / max(lx, 1e-300))
    notes = [f"kyp certificate before repair: lambda_min(P) = {pmin:.3g}, lambda_max(A^T P + P A) = {lyap:.3g}"]
    if t > 0:
        P = P + t * Xl
        notes.append(f"repaired with P + {t:.3g} X (A^T X + X A = -I): lambda_min(P) = "
                     f"{float(np.linalg.eigvalsh(P)[0]):.3g}, lambda_max(A^T P + P A) = "
                     f"{float(np.linalg.eigvalsh(A.T @ P + P @ A)[-1]):.3g}")
    return P, notes
