"""Pole clusters decided by the data, not by the round-off of one eigenvalue solver.

Every entry of A is taken as known to a few units of round-off of its own magnitude. The first-order
effect of such a componentwise perturbation on a simple eigenvalue lambda (right/left eigenvectors
x, y) is eps |y|^T |A| |x| / |y^H x|; the backward error of the eigenvalue solver itself adds
eps ||A|| / |y^H x| (both in the exactly balanced coordinates, where these numbers do not depend
on a diagonal scaling of the states). Eigenvalues whose disks overlap are one cluster; a cluster is
taken out of an ordered complex Schur form (its invariant subspace stays well conditioned even
when the eigenvectors are not), its centre is trace(T11)/k, the radius of the centre is
eps ||A|| ||P|| (P the spectral projector) and its Jordan structure follows from the nilpotency of
T11 - centre I. Classification of a cluster:

- ``origin``: the centre is within its radius of 0 and T11 - cI is nilpotent (index 1 or 2 allowed);
- ``imaginary_axis``: the centre is within its radius of the axis (a lossless mode), semisimple;
- ``damped`` / ``unstable``: the real part is beyond the radius on either side;
- ``jordan_on_axis``: a non-semisimple cluster on the axis (index > 1; at the origin index > 2);
- ``undecided``: the disks overlap the axis or other clusters but the cluster is not one pole.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from higs_cli.verdicts import PoleClass

_EPS = np.finfo(float).eps
SAFETY = 2.0  # measured: the actual eigenvalue error after a cond-1e6 similarity is <= 0.6x the estimate


@dataclass(frozen=True)
class PoleCluster:
    """One pole or a cluster of poles that the data cannot separate."""

    center: complex
    members: tuple[int, ...]  # indices into the pole list
    radius: float  # how far round-off of the entries of A can move the centre (rad/s)
    classification: PoleClass
    method: str
    index: int = 1  # Jordan index (1: semisimple)
    spread: float = 0.0  # max distance of a computed member from the centre

    def to_dict(self) -> dict:
        return {"center": {"re": float(self.center.real), "im": float(self.center.imag)}, "members": list(self.members), "multiplicity": len(self.members),
                "radius": float(self.radius), "classification": self.classification, "method": self.method,
                "jordan_index": int(self.index), "spread": float(self.spread)}


@dataclass(frozen=True)
class PoleSet:
    poles: np.ndarray
    radius: np.ndarray  # per pole (first order, or the cluster's radius for cluster members)
    clusters: tuple[PoleCluster, ...]
    Ab: np.ndarray  # balanced A (exact similarity by powers of 2)
    d: np.ndarray  # x = diag(d) x_b
    VL: np.ndarray | None = None  # left / right unit eigenvectors of Ab (columns, as eig gives them)
    VR: np.ndarray | None = None
    # the complex Schur form of Ab, computed once on first use (:func:`schur_cluster`) and reordered
    # for every cluster: O(n^2) per cluster instead of a new O(n^3) Schur decomposition
    schur: dict = field(default_factory=dict, compare=False, repr=False)

    def of(self, kind: str) -> list[PoleCluster]:
        return [c for c in self.clusters if c.classification == kind]

    def member_class(self) -> np.ndarray:
        out = np.empty(self.poles.size, object)
        for c in self.clusters:
            for i in c.members:
                out[i] = c.classification
        return out


def _balanced(A: np.ndarray):
    from scipy.linalg import matrix_balance

    _, (d, _p) = matrix_balance(A, permute=False, separate=True)
    d = np.asarray(d, float)
    return A * d[None, :] / d[:, None], d


def _groups(lam: np.ndarray, r: np.ndarray) -> list[list[int]]:
    n = lam.size
    parent = list(range(n))

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    # the overlapping pairs from one vectorized comparison (rows of at most 512 poles at a time), joined
    # in the order of the former double loop (i ascending, then j): the same groups
    for s0 in range(0, n, 512):
        rows = np.arange(s0, min(s0 + 512, n))
        hit = np.abs(lam[rows, None] - lam[None, :]) <= r[rows, None] + r[None, :]
        hit &= np.arange(n)[None, :] > rows[:, None]
        for i, j in zip(*np.nonzero(hit)):
            parent[find(int(rows[i]))] = find(int(j))
    g: dict[int, list[int]] = {}
    for i in range(n):
        g.setdefault(find(i), []).append(i)
    return list(g.values())


def schur_cluster(Ab: np.ndarray, lam: np.ndarray, members: list[int], cache: dict | None = None):
    """(T11, Z1, L, ||P||) of the invariant subspace of the ``members`` eigenvalues, or None.

    P = Z1 L is the spectral projector (L = Z1^H - X Z2^H, X from the Sylvester equation
    T11 X - X T22 = -T12). The complex Schur form of Ab is computed once (kept in ``cache``, a
    :class:`PoleSet`'s) and reordered for each cluster by LAPACK's ztrsen (the selected eigenvalues
    moved to the top by unitary swaps); X comes from the triangular Sylvester solver ztrsyl."""
    from scipy.linalg import lapack, schur

    n, k = Ab.shape[0], len(members)
    sel = np.zeros(n, bool)
    sel[members] = True
    cache = {} if cache is None else cache
    if "TZ" not in cache:
        cache["TZ"] = schur(Ab.astype(complex), output="complex")
    T0, Z0 = cache["TZ"]
    # each diagonal entry of the Schur form is the computed eigenvalue nearest to it
    pick = sel[np.argmin(np.abs(np.diag(T0)[:, None] - lam[None, :]), axis=1)].astype(np.int32)
    T, Z, _, sdim, _, _, info = lapack.ztrsen(pick, T0, Z0, job="N")
    if info != 0 or sdim != k:
        return None
    T11, T12, T22 = T[:k, :k], T[:k, k:], T[k:, k:]
    if k < n:
        X, scale, info = lapack.ztrsyl(T11, T22, -T12, isgn=-1)
        if info < 0 or not (scale > 0) or not np.all(np.isfinite(X)):
            return None
        X = X / scale
        L = Z[:, :k].conj().T - X @ Z[:, k:].conj().T
        pn = float(np.sqrt(1.0 + np.linalg.norm(X, 2) ** 2))
    else:
        L, pn = Z[:, :k].conj().T, 1.0
    return T11, Z[:, :k], L, pn


def cluster_projector(ps: PoleSet, members: list[int]):
    """(T11, Z1, L, ||P||) of a cluster's invariant subspace, as :func:`schur_cluster` gives them.

    One simple pole takes them from its eigenvectors, P = v w^H / (w^H v): Z1 = v / ||v||,
    L = ||v|| w^H / (w^H v), ||P|| = ||v|| ||w|| / |w^H v| (the same quantities as the ordered Schur
    form's in exact arithmetic, O(n) instead of O(n^3) per pole); only clusters of several poles
    need the ordered Schur form.
    """
    if len(members) == 1 and ps.VL is not None and ps.VR is not None:
        i = members[0]
        v, w = ps.VR[:, i], ps.VL[:, i]
        nv, nw = np.linalg.norm(v), np.linalg.norm(w)
        s = np.vdot(w, v)
        if nv > 0 and nw > 0 and abs(s) > 0:
            Z1 = (v / nv)[:, None]
            L = (nv / s) * w.conj()[None, :]
            return np.array([[ps.poles[i]]], complex), Z1, L, float(nv * nw / abs(s))
    return schur_cluster(ps.Ab, ps.poles, list(members), ps.schur)


def _jordan_index(N: np.ndarray, tol: float) -> int:
    """Smallest q with ||N^q|| <= tol^q-level (0 when not nilpotent within tolerance up to q = k)."""
    k = N.shape[0]
    t = max(np.linalg.norm(N, 2), 1e-300)
    if t <= tol:
        return 1
    M = N.copy()
    for q in range(2, k + 1):
        M = M @ N
        if np.linalg.norm(M, 2) <= tol * t ** (q - 1):
            return q
    return 0


def _classify_simple(c: complex, r: float) -> str:
    if abs(c) <= r:
        return PoleClass.ORIGIN
    if abs(c.real) <= r:
        return PoleClass.IMAGINARY_AXIS
    return PoleClass.DAMPED if c.real < 0 else PoleClass.UNSTABLE


def classify_poles(A: np.ndarray) -> PoleSet:
    """Poles of A with their round-off radii and clusters (see the module docstring)."""
    from scipy.linalg import eig

    n = A.shape[0]
    if n == 0:
        return PoleSet(np.empty(0, complex), np.empty(0), (), A, np.ones(0))
    Ab, d = _balanced(A)
    lam, VL, VR = eig(Ab, left=True, right=True)
    from higs_cli.lti.structure import norm2

    nA = max(norm2(Ab), 1e-300)  # block by block for a block-diagonal A
    s = np.abs(np.sum(VL.conj() * VR, axis=0))
    s = np.maximum(s, 1e-300)
    # comp_j = |y_j|^T |A| |x_j|, as one product |A| |VR| (the triple-index einsum was O(n^3) without BLAS);
    # a mostly-zero A (block diagonal, modal) as a sparse product: O(nnz n)
    aA = np.abs(Ab)
    if np.count_nonzero(aA) <= 0.1 * n * n:
        from scipy.sparse import csr_matrix

        AX = csr_matrix(aA) @ np.abs(VR)
    else:
        AX = aA @ np.abs(VR)
    comp = np.sum(np.abs(VL) * AX, axis=0)
    r = SAFETY * _EPS * (comp + n * nA) / s
    # a defective (Jordan-2) eigenvalue has no first-order condition: round-off eps splits it by
    # ~sqrt(eps) ||A||, which is then its radius (longer chains split further and are caught below)
    r = np.minimum(r, nA * np.sqrt(SAFETY * _EPS * n))
    clusters: list[PoleCluster] = []
    radius = r.copy()
    cache: dict = {}
    for g in _groups(lam, r):
        if len(g) == 1:
            i = g[0]
            clusters.append(PoleCluster(complex(lam[i]), (i,), float(r[i]), _classify_simple(complex(lam[i]), r[i]),
                                        "first-order componentwise eigenvalue condition"))
            continue
        others = np.delete(np.abs(lam), g)
        clusters.append(_cluster(Ab, lam, g, r, nA, float(others.max()) if others.size else nA, cache))
        for i in g:
            radius[i] = max(clusters[-1].radius, clusters[-1].spread)
    clusters.sort(key=lambda c: (abs(c.center), c.center.imag))
    return PoleSet(lam, radius, tuple(clusters), Ab, d, VL, VR, cache)


def _cluster(Ab, lam, g, r, nA, scale, cache=None) -> PoleCluster:
    k = len(g)
    res = schur_cluster(Ab, lam, g, cache)
    spread0 = float(np.max(np.abs(lam[g] - lam[g].mean())))
    if res is None:
        return PoleCluster(complex(lam[g].mean()), tuple(g), float(np.max(r[g])), PoleClass.UNDECIDED,
                           "ordered Schur form failed to separate the cluster", 0, spread0)
    T11, _, _, pn = res
    c = complex(np.trace(T11) / k)
    rc = SAFETY * _EPS * k * nA * pn  # radius of the cluster's centre (the mean is well conditioned)
    spread = float(np.max(np.abs(lam[g] - c)))
    N = T11 - c * np.eye(k)
    tol = SAFETY * _EPS * k * nA * pn
    q = _jordan_index(N, tol)
    t = max(np.linalg.norm(N, 2), 1e-300)
    if q and spread > 10.0 * ((tol * t ** (q - 1)) ** (1.0 / q) + rc):
        q = 0  # the computed members are farther apart than a perturbed Jordan block of index q splits
    method = f"ordered Schur form of a {k}-pole cluster (||P|| = {pn:.3g}, ||T11 - cI|| = {np.linalg.norm(N, 2):.3g})"
    if q == 0:
        # distinct poles whose round-off disks overlap: decided only if they all agree
        kinds = {_classify_simple(complex(lam[i]), r[i]) for i in g}
        kind = kinds.pop() if len(kinds) == 1 else PoleClass.UNDECIDED
        if kind in (PoleClass.ORIGIN, PoleClass.IMAGINARY_AXIS):
            kind = PoleClass.UNDECIDED  # several poles within round-off of the axis that are not one pole
        return PoleCluster(c, tuple(g), float(max(rc, spread)), kind,
                           method + "; not one repeated pole, the members' disks overlap", 0, spread)
    kind = _classify_simple(c, rc)
    # a perturbed Jordan block of index q splits by (tol ||N||^(q-1))^(1/q): a damped or unstable
    # centre is decided only if that split cannot reach the axis
    split = (tol * t ** (q - 1)) ** (1.0 / q) if q > 1 else 0.0
    if kind in (PoleClass.DAMPED, PoleClass.UNSTABLE) and abs(c.real) <= rc + split:
        kind = PoleClass.UNDECIDED
        method += "; the Jordan split reaches the imaginary axis"
    if kind in (PoleClass.ORIGIN, PoleClass.IMAGINARY_AXIS) and spread > 1e-3 * max(abs(c), scale):
        kind = PoleClass.UNDECIDED  # the members are spread over the plant's own scale: not one pole
        method += f"; members spread {spread:.3g}, comparable to the other poles ({scale:.3g})"
    if kind == PoleClass.ORIGIN and q > 2:
        kind = PoleClass.JORDAN_ON_AXIS
    elif kind == PoleClass.IMAGINARY_AXIS and q > 1:
        kind = PoleClass.JORDAN_ON_AXIS
    return PoleCluster(c, tuple(g), float(rc + split), kind, method + f"; Jordan index {q}", q, spread)
