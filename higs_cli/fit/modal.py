"""The modal fit that is negative imaginary by construction.

``G(s) = D + R_0 / s^2 + sum_k R_k w_k^2 / (s^2 + 2 z_k w_k s + w_k^2) + sum_j R_j a_j / (s + a_j)``
with every ``R = R^T >= 0`` and ``D = D^T``. Each term is NI on its own (its ``j(G - G^*)`` is a
nonnegative multiple of ``R`` for w > 0, and ``-R_0 / w^2`` is real), so the sum is NI exactly,
whatever the residues are, as long as they are PSD. The residues come from a weighted least-squares
problem with PSD constraints (cvxpy + Clarabel); each basis function is scaled to unit size on the
data (the scalar scaling leaves the PSD cone unchanged, and without it the interior-point solver
returns inaccurate "optimal" points on lightly damped modes). The solver's answer is then projected
onto the PSD cone exactly (eigenvalues below zero set to zero), so NI never depends on a solver
tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from higs_cli.plant import StateSpace


@dataclass(frozen=True)
class ModalModel:
    """The fitted terms, in rad/s. ``rigid`` is ``R_0`` of ``R_0 / s^2`` (None: no such term)."""

    freq: np.ndarray           # (K,) w_k
    zeta: np.ndarray           # (K,) z_k (0 = lossless)
    R_modes: np.ndarray        # (K, p, p)
    real: np.ndarray           # (J,) a_j > 0
    R_real: np.ndarray         # (J, p, p)
    rigid: np.ndarray | None   # (p, p) or None
    D: np.ndarray              # (p, p)

    @property
    def p(self) -> int:
        return self.D.shape[0]


def _vech_basis(p: int) -> list[np.ndarray]:
    """Symmetric p x p basis matrices E_ij (i <= j)."""
    out = []
    for i in range(p):
        for j in range(i, p):
            E = np.zeros((p, p))
            E[i, j] = E[j, i] = 1.0
            out.append(E)
    return out


def term_responses(model: ModalModel, omega: np.ndarray) -> list[np.ndarray]:
    """Scalar frequency function of every term at ``omega``: modes, reals, rigid (if any)."""
    s = 1j * np.asarray(omega, float)
    out = [w**2 / (s**2 + 2 * z * w * s + w**2) for w, z in zip(model.freq, model.zeta)]
    out += [a / (s + a) for a in model.real]
    if model.rigid is not None:
        out.append(1 / s**2)
    return out


def evaluate(model: ModalModel, omega: np.ndarray) -> np.ndarray:
    """``G(j omega)`` of the modal model, (nf, p, p)."""
    terms = term_responses(model, omega)
    mats = list(model.R_modes) + list(model.R_real) + ([model.rigid] if model.rigid is not None else [])
    G = np.broadcast_to(model.D.astype(complex), (len(omega), model.p, model.p)).copy()
    for f, R in zip(terms, mats):
        G += f[:, None, None] * R[None]
    return G


def fit_modal_residues(omega: np.ndarray, H: np.ndarray, weight: np.ndarray, model: ModalModel, *,
                       feedthrough: bool = False, psd: bool = True) -> ModalModel:
    """Residues of ``model``'s terms (poles kept) by weighted LS; PSD-constrained unless ``psd=False``.

    With ``psd=True`` the result is projected onto the PSD cone exactly after the solve.
    """
    nf, p, _ = H.shape
    terms = term_responses(model, omega)
    E = _vech_basis(p)
    q = len(E)
    cols, scales = [], []
    for f in terms + ([np.ones(nf, complex)] if feedthrough else []):
        block = [(weight[:, None, None] * f[:, None, None] * Eij[None]).reshape(nf * p * p) for Eij in E]
        sc = max(float(np.linalg.norm(f * weight)), 1e-300)
        scales.append(sc)
        cols += [b / sc for b in block]
    A = np.stack(cols, axis=1)
    A = np.concatenate([A.real, A.imag], axis=0)
    y = (weight[:, None, None] * H).reshape(nf * p * p)
    y = np.concatenate([y.real, y.imag])
    Qm, Rm = np.linalg.qr(A)
    z = Qm.T @ y
    n_psd = len(terms)
    x = np.linalg.lstsq(Rm, z, rcond=None)[0]
    if psd and n_psd and not _all_psd(x, scales, E, q, n_psd):
        # the unconstrained optimum is infeasible, so the constrained one is on the cone's boundary
        x = _solve_psd(Rm, z, p, q, n_psd, feedthrough)
    mats = []
    for t in range(len(scales)):
        M = sum(x[t * q + i] * E[i] for i in range(q)) / scales[t]
        M = 0.5 * (M + M.T)
        if psd and t < n_psd:
            M = psd_clip(M)
        mats.append(M)
    K, J = model.freq.size, model.real.size
    rigid = mats[K + J] if model.rigid is not None else None
    D = mats[-1] if feedthrough else np.zeros((p, p))
    return replace(model, R_modes=np.array(mats[:K]).reshape(K, p, p), R_real=np.array(mats[K:K + J]).reshape(J, p, p),
                   rigid=rigid, D=D)


def truncate_rank(model: ModalModel, rel: float) -> tuple[ModalModel, int]:
    """Drop the directions of each residue whose eigenvalue is below ``rel`` times its largest
    (they carry less than that fraction of the term: below the noise, they only add states).
    Returns the model and the number of directions dropped; PSD is kept exactly."""
    dropped = 0

    def cut(R: np.ndarray) -> np.ndarray:
        nonlocal dropped
        lam, V = np.linalg.eigh(R)
        top = lam.max(initial=0.0)
        keep = lam >= rel * top
        dropped += int(np.sum(~keep & (lam > 0)))
        lam = np.where(keep, lam, 0.0)
        out = (V * lam) @ V.T
        return 0.5 * (out + out.T)

    Rm = np.array([cut(R) for R in model.R_modes]).reshape(model.R_modes.shape)
    Rr = np.array([cut(R) for R in model.R_real]).reshape(model.R_real.shape)
    rigid = cut(model.rigid) if model.rigid is not None else None
    return replace(model, R_modes=Rm, R_real=Rr, rigid=rigid), dropped


def psd_clip(M: np.ndarray) -> np.ndarray:
    """The nearest symmetric PSD matrix (Frobenius norm): negative eigenvalues set to zero."""
    lam, V = np.linalg.eigh(0.5 * (M + M.T))
    lam = np.clip(lam, 0.0, None)
    out = (V * lam) @ V.T
    return 0.5 * (out + out.T)


def _all_psd(x: np.ndarray, scales: list[float], E: list[np.ndarray], q: int, n_psd: int) -> bool:
    """True when every PSD-constrained residue of the LS solution ``x`` is already PSD: then ``x``
    is also the constrained optimum (a convex problem whose unconstrained minimizer is feasible)."""
    for t in range(n_psd):
        M = sum(x[t * q + i] * E[i] for i in range(q))
        if np.linalg.eigvalsh(0.5 * (M + M.T))[0] < 0:
            return False
    return True


def _solve_psd(Rm: np.ndarray, z: np.ndarray, p: int, q: int, n_psd: int, feedthrough: bool) -> np.ndarray:
    import cvxpy as cp

    x = cp.Variable(Rm.shape[1])
    cons = []
    for t in range(n_psd):
        xt = x[t * q:(t + 1) * q]
        if p == 1:
            cons.append(xt >= 0)
            continue
        S = cp.Variable((p, p), symmetric=True)
        k = 0
        for i in range(p):
            for j in range(i, p):
                cons.append(S[i, j] == xt[k])
                k += 1
        cons.append(S >> 0)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(Rm @ x - z)), cons)
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError:
        prob.solve(solver=cp.SCS, eps=1e-9)
    if x.value is None:  # solver gave nothing usable: the unconstrained solution, clipped later
        return np.linalg.lstsq(Rm, z, rcond=None)[0]
    return np.asarray(x.value, float)


def to_state_space(model: ModalModel, tol: float = 0.0) -> StateSpace:
    """A minimal real realization: one (q, dq/dt) pair per nonzero eigenvalue of each R_k.

    For ``R_k = L L^T`` (rank r): ``B`` rows ``w_k L^T``, ``C`` columns ``w_k L`` give
    ``w_k^2 L L^T / (s^2 + 2 z w s + w^2)``; first-order terms ``a L L^T / (s + a)`` and
    the rigid body ``L L^T / s^2`` likewise.
    """
    p = model.p
    blocks_A, blocks_B, blocks_C = [], [], []

    def factors(R: np.ndarray) -> np.ndarray:
        lam, V = np.linalg.eigh(R)
        keep = lam > max(tol, 1e-13 * max(lam.max(initial=0.0), 0.0)) if lam.size else lam > 0
        return V[:, keep] * np.sqrt(lam[keep])

    for w, z, R in zip(model.freq, model.zeta, model.R_modes):
        for l in factors(R).T:
            blocks_A.append(np.array([[0.0, 1.0], [-w**2, -2 * z * w]]))
            blocks_B.append(np.vstack([np.zeros((1, p)), w * l[None, :]]))
            blocks_C.append(np.hstack([w * l[:, None], np.zeros((p, 1))]))
    for a, R in zip(model.real, model.R_real):
        for l in factors(R).T:
            blocks_A.append(np.array([[-a]]))
            blocks_B.append(np.sqrt(a) * l[None, :])
            blocks_C.append(np.sqrt(a) * l[:, None])
    if model.rigid is not None:
        for l in factors(model.rigid).T:
            blocks_A.append(np.array([[0.0, 1.0], [0.0, 0.0]]))
            blocks_B.append(np.vstack([np.zeros((1, p)), l[None, :]]))
            blocks_C.append(np.hstack([l[:, None], np.zeros((p, 1))]))
    n = sum(b.shape[0] for b in blocks_A)
    A = np.zeros((n, n))
    k = 0
    for blk in blocks_A:
        r = blk.shape[0]
        A[k:k + r, k:k + r] = blk
        k += r
    B = np.vstack(blocks_B) if blocks_B else np.zeros((0, p))
    C = np.hstack(blocks_C) if blocks_C else np.zeros((p, 0))
    return StateSpace(A, B, C, 0.5 * (model.D + model.D.T))
