"""Stability, lossless modes and poles at the origin, decided from the pole clusters.

The frequency test cannot see the sign of a pole on the imaginary axis (j(G - G*) vanishes between
lossless modes) nor the double-pole coefficient at s = 0 (G(jw) ~ -M2 / w^2 is real), so they are
checked here, each against its own round-off radius:

- a lossless mode (cluster at +-j w0, semisimple): NI needs its residue K = j lim (s - j w0) G(s),
  summed over the cluster, Hermitian PSD;
- a double pole at the origin: NI needs M2 = lim s^2 G(s) Hermitian PSD;
- a non-semisimple pole on the axis (or a Jordan chain longer than 2 at the origin) is not NI.

The residues come from the spectral projector P = Z1 L of the cluster's invariant subspace: from the
left and right eigenvectors for one simple pole (P = v w^H / (w^H v)), from an ordered Schur form
for a cluster of several poles (it stays well conditioned when their eigenvectors are not).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from higs_cli.lti.structure import norm2
from higs_cli.ni.poles import SAFETY, PoleSet, classify_poles, cluster_projector, schur_cluster
from higs_cli.ni.result import Check
from higs_cli.verdicts import PoleClass

_EPS = np.finfo(float).eps
EIG_BACKWARD = 10.0  # the eigensolver's backward error is taken as EIG_BACKWARD n eps ||A||


@dataclass(frozen=True)
class AxisResult:
    poles: PoleSet
    checks: tuple[Check, ...]
    causes: tuple[str, ...]  # confident failures
    undecided: tuple[str, ...]  # what the data cannot decide
    stable: bool
    hurwitz: bool
    is_origin: np.ndarray
    axis_freqs: tuple[float, ...]


def _residue(ps: PoleSet, Bb, Cb, members, power: int, nA: float | None = None):
    """(C P B or C P N B, its round-off radius, ||P||): residue (power 0) or s^2 coefficient (power 1)."""
    res = cluster_projector(ps, list(members))
    if res is None:
        return None
    T11, Z1, L, pn = res
    n = ps.Ab.shape[0]
    if nA is None:  # ||Ab||_2 is an O(n^3) SVD: callers with many clusters pass it
        nA = max(norm2(ps.Ab), 1e-300)
    others = np.delete(ps.poles, list(members))
    c = np.trace(T11) / len(members)
    gap = float(np.min(np.abs(others - c))) if others.size else nA
    left, right = Cb @ Z1, L @ Bb
    mid = np.eye(len(members)) if power == 0 else T11 - c * np.eye(len(members))
    R = left @ mid @ right
    # entries known to eps: B and C directly, A through the projector (its sensitivity ~ ||P|| / gap);
    # the eigensolver's own backward error, p(n) eps ||A|| with p(n) = EIG_BACKWARD n, moves the projector
    # the same way (measured: the skew part of jR of a rotated lossless mode reached 3.8x the radius
    # without the factor n EIG_BACKWARD, over 300 random rigid + flexible plants)
    size = np.linalg.norm(left, 2) * np.linalg.norm(right, 2) * max(np.linalg.norm(mid, 2), 1.0 if power == 0 else 0.0)
    rad = SAFETY * _EPS * (size * (n + EIG_BACKWARD * n * nA * pn / max(gap, 1e-300))
                           + np.linalg.norm(left, 2) * np.linalg.norm(right, 2) * EIG_BACKWARD * n * nA * pn * power)
    return R, float(rad), pn


def axis_checks(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> AxisResult:
    """Stability and the exact checks of the imaginary-axis and origin poles (see module docstring)."""
    ps = classify_poles(A)
    Bb, Cb = B / ps.d[:, None], C * ps.d[None, :]
    kinds = ps.member_class()
    checks: list[Check] = []
    causes: list[str] = []
    undecided: list[str] = []
    is_origin = np.array([k == PoleClass.ORIGIN for k in kinds], bool) if kinds.size else np.zeros(0, bool)
    bad = [c for c in ps.clusters if c.classification in (PoleClass.UNSTABLE, PoleClass.JORDAN_ON_AXIS)]
    und = [c for c in ps.clusters if c.classification == PoleClass.UNDECIDED]
    origin_cl = ps.of(PoleClass.ORIGIN)
    max_re = float(np.max(ps.poles.real)) if ps.poles.size else -np.inf
    parts = [f"max Re(lambda) = {max_re:.6g}"]
    for c in bad:
        parts.append(f"{c.classification.replace('_', ' ')} cluster at {c.center:.6g} (radius {c.radius:.2g}, "
                     f"Jordan index {c.index})")
    for c in und:
        parts.append(f"cluster at {c.center:.6g} of {len(c.members)} pole(s) with round-off radius {c.radius:.3g}: "
                     "the data cannot tell damped, lossless and unstable apart")
        undecided.append(f"{len(c.members)} pole(s) near {c.center:.4g} are not decided by the data (round-off "
                         f"radius {c.radius:.3g} reaches the imaginary axis or other poles; {c.method})")
    n_axis = sum(len(c.members) for c in ps.clusters if c.classification in (PoleClass.IMAGINARY_AXIS, PoleClass.ORIGIN))
    parts.append(f"{n_axis} pole(s) on the imaginary axis within round-off "
                 f"({int(is_origin.sum())} at the origin); {len(ps.clusters)} cluster(s)")
    stable = not bad
    checks.append(Check("stable", stable, max_re, "; ".join(parts)))
    if bad:
        causes.append("unstable plant (a pole in the open right half-plane or a non-semisimple imaginary-axis pole)")
    hurwitz = all(c.classification == PoleClass.DAMPED for c in ps.clusters)
    axis = [c for c in ps.of(PoleClass.IMAGINARY_AXIS) if c.center.imag > 0]
    freqs = []
    if axis:
        worst, where, rad_w, skew_w = np.inf, None, 0.0, 0.0
        notes: list[str] = []
        n_wrong = len(causes)
        nA = max(norm2(ps.Ab), 1e-300)
        for c in axis:
            out = _residue(ps, Bb, Cb, c.members, 0, nA)
            if out is None:
                undecided.append(f"residue at {c.center.imag:.6g} rad/s: cluster not separable")
                continue
            R, rad, _ = out
            K = 1j * R
            h = float(np.linalg.eigvalsh(0.5 * (K + K.conj().T))[0])
            sk = float(np.linalg.norm(K - K.conj().T, 2) / 2)
            freqs.append(float(c.center.imag))
            score = min(h + rad, rad - sk)
            if score < worst:
                worst, where, rad_w, skew_w = score, float(c.center.imag), rad, sk
            if h < -rad:
                causes.append(f"wrong-sign lossless mode at {c.center.imag:.6g} rad/s (lambda_min(j R) = {h:.4g}, "
                              f"round-off radius {rad:.2g})")
            elif sk > rad and c.center.real < 0:
                # not a lossless NI mode, but computed damped: a damped mode's residue is Hermitian only
                # up to O(zeta), and the frequency test, which samples around the pole, judges it
                notes.append(f"pole at {c.center:.6g} is within round-off ({c.radius:.3g}) of the axis with a "
                             f"non-Hermitian residue (||skew(jR)|| = {sk:.3g}): judged as a damped mode by the "
                             "frequency test")
            elif sk > rad:
                undecided.append(f"pole at {c.center:.6g} is within round-off ({c.radius:.3g}) of the axis but its "
                                 f"residue is not Hermitian (||skew(jR)|| = {sk:.3g} > {rad:.2g}): damped or not "
                                 "cannot be decided")
        checks.append(Check("imaginary-axis poles: j * residue >= 0", len(causes) == n_wrong,
                            float(worst) if np.isfinite(worst) else None,
                            "min over lossless clusters of min(lambda_min(herm jR) + r, r - ||skew jR||), r the "
                            "residue's round-off radius" + (f"; worst at {where:.6g} rad/s (r = {rad_w:.2g}, "
                                                            f"||skew|| = {skew_w:.2g})" if where is not None else "")
                            + "".join(f"; {t}" for t in notes)))
    for c in origin_cl:
        if c.index != 2:
            continue
        out = _residue(ps, Bb, Cb, c.members, 1)
        if out is None:
            undecided.append("origin cluster not separable: lim s^2 G(s) not computed")
            continue
        M2, rad, _ = out
        Mh = 0.5 * (M2 + M2.conj().T)
        m = float(np.linalg.eigvalsh(Mh)[0])
        sk = float(np.linalg.norm(M2 - M2.conj().T, 2) / 2)
        ok = m >= -rad and sk <= rad
        checks.append(Check("origin: lim s^2 G(s) >= 0", bool(ok), m,
                            f"double-pole coefficient M2 = C P N B at s = 0 (P the spectral projector of the origin "
                            f"cluster, N its nilpotent part): lambda_min(herm M2) = {m:.4g}, ||skew M2|| = {sk:.3g}, "
                            f"round-off radius {rad:.2g}"))
        if m < -rad:
            causes.append(f"double pole at the origin with negative coefficient (lim s^2 G(s) has eigenvalue {m:.4g})")
        elif not ok:
            causes.append(f"double pole at the origin with a non-symmetric coefficient (||skew M2|| = {sk:.3g})")
    return AxisResult(ps, tuple(checks), tuple(causes), tuple(undecided), stable, hurwitz, is_origin, tuple(freqs))


HIDDEN_FACTOR = 100.0  # measured: hidden modes < 0.01x the round-off level, visible ones > 1e10x


def _pbh(L, Z1, Bb, Cb, k: int, nBb: float, nCb: float) -> tuple[float, float]:
    """(sigma_k(L B) / (||L|| ||B||), sigma_k(C Z1) / (||C|| ||Z1||)): PBH on an invariant subspace."""
    LB, CZ = L @ Bb, Cb @ Z1
    sc = np.linalg.svd(LB, compute_uv=False) if LB.size else np.zeros(0)
    so = np.linalg.svd(CZ, compute_uv=False) if CZ.size else np.zeros(0)
    ctr = float(sc[k - 1]) / max(np.linalg.norm(L, 2) * nBb, 1e-300) if sc.size >= k else 0.0
    obs = float(so[k - 1]) / max(nCb * np.linalg.norm(Z1, 2), 1e-300) if so.size >= k else 0.0
    return ctr, obs


def hidden_modes(ps: PoleSet, B: np.ndarray, C: np.ndarray) -> list[tuple[complex, float, float, float]]:
    """Per cluster: (centre, controllability, observability, round-off level), as
    :func:`_hidden_modes_connected` gives them; a block-diagonal A (up to a permutation: a modal
    realization) is split into its blocks first. Entries known to eps of their own magnitude cannot
    couple blocks whose coupling entries are exactly zero, so each simple pole's PBH test is its own
    block's, and the level no longer carries ||A|| / gap for a close pole of another block (iss: modes
    7e-8 rad/s apart in different 2x2 blocks). A cluster with members in several blocks keeps the
    test of the whole realization."""
    from higs_cli.lti.structure import block_indices, diagonal_blocks

    ncomp, label = diagonal_blocks(ps.Ab)
    if ncomp <= 1 or ps.VR is None:
        return _hidden_modes_connected(ps, B, C)
    # the block of each pole: where its right eigenvector lives (exactly, for a block-diagonal A)
    block = label[np.argmax(np.abs(ps.VR), axis=0)]
    # a pole repeated in several blocks is one cluster: its PBH test is joint (geometric multiplicity > 1)
    joint = [c for c in ps.clusters if len({int(block[i]) for i in c.members}) > 1]
    out = _hidden_modes_connected(ps, B, C, joint) if joint else []
    Bb, Cb = B / ps.d[:, None], C * ps.d[None, :]
    for idx in block_indices(label):
        if idx.size == 1:
            # a 1x1 block [a]: its pole is a, L = Z1 = 1 and ||P|| = 1, so the PBH ratios are 1 (or 0 for a
            # zero row of B / column of C) and the level is SAFETY eps (1 + ||A_k|| ||P|| / gap) with gap =
            # ||A_k|| (no other pole in the block): what the general test gives, without its O(1) overhead
            i = int(idx[0])
            found = [(complex(ps.Ab[i, i]), 1.0 if np.any(Bb[i] != 0) else 0.0, 1.0 if np.any(Cb[:, i] != 0) else 0.0,
                      float(SAFETY * _EPS * (1 + 1.0)))]
        else:
            found = _hidden_modes_connected(classify_poles(ps.Ab[np.ix_(idx, idx)]), Bb[idx], Cb[:, idx])
        for h in found:
            if not any(abs(h[0] - c.center) <= c.radius + c.spread + 1e-12 * abs(c.center) for c in joint):
                out.append(h)
    return out


def _hidden_modes_connected(ps: PoleSet, B: np.ndarray, C: np.ndarray,
                            clusters=None) -> list[tuple[complex, float, float, float]]:
    """Per cluster: (centre, controllability, observability, round-off level).

    Controllability of the cluster's k poles: sigma_k(L B) / (||L|| ||B||), with L the left factor of its
    spectral projector (rank k needed: PBH on the invariant subspace); observability sigma_k(C Z1) /
    (||C|| ||Z1||). Both are judged against how far round-off in A moves the subspace,
    eps (n + ||A|| ||P|| / gap), in the balanced coordinates.
    """
    Bb, Cb = B / ps.d[:, None], C * ps.d[None, :]
    n = ps.Ab.shape[0]
    nA = max(norm2(ps.Ab), 1e-300)
    nBb, nCb = np.linalg.norm(Bb, 2), np.linalg.norm(Cb, 2)
    out = []
    for c in (ps.clusters if clusters is None else clusters):
        if c.center.imag < 0:
            continue  # the conjugate cluster says the same
        res = cluster_projector(ps, list(c.members))
        if res is None:
            continue
        T11, Z1, L, pn = res
        k = len(c.members)
        if k > 1 and c.index == 0:
            continue  # distinct poles with overlapping disks: no eigenspace to test
        others = np.delete(ps.poles, list(c.members))
        gap = float(np.min(np.abs(others - c.center))) if others.size else nA
        if k > 1 and c.index > 1:
            # Jordan chains: PBH concerns the eigenvectors only, the null spaces of N = T11 - cI
            U, sv, Vh = np.linalg.svd(T11 - c.center * np.eye(k))
            g = int(np.sum(sv <= SAFETY * _EPS * k * nA * pn))
            g = max(g, 1)
            Z1, L = Z1 @ Vh[-g:].conj().T, U[:, -g:].conj().T @ L
            k = g
        ctr, obs = _pbh(L, Z1, Bb, Cb, k, nBb, nCb)
        lvl = SAFETY * _EPS * (n + nA * pn / max(gap, 1e-300))
        if k == 1 and min(ctr, obs) <= HIDDEN_FACTOR * lvl and others.size:
            # a close neighbour makes one eigenvector ill-determined (lvl ~ ||A|| / gap), but the pair's
            # invariant subspace is not: if L B (C Z1) of the pole and its nearest neighbour has full
            # rank 2, no left (right) eigenvector in it annihilates B (C), so both are controllable
            # (observable); the pair's level uses its own gap to the remaining poles
            j = int(np.argmin(np.abs(ps.poles - c.center) + np.where(np.arange(n) == c.members[0], np.inf, 0.0)))
            pair = [c.members[0], j]
            res2 = schur_cluster(ps.Ab, ps.poles, pair, ps.schur)
            rest = np.delete(ps.poles, pair)
            if res2 is not None:
                _, Z2, L2, pn2 = res2
                gap2 = float(np.min(np.abs(rest - c.center))) if rest.size else nA
                lvl2 = SAFETY * _EPS * (n + nA * pn2 / max(gap2, 1e-300))
                c2, o2 = _pbh(L2, Z2, Bb, Cb, 2, nBb, nCb)
                if ctr <= HIDDEN_FACTOR * lvl and c2 > HIDDEN_FACTOR * lvl2:
                    ctr = c2 * lvl / lvl2  # reported in units of this pole's level, as the others
                if obs <= HIDDEN_FACTOR * lvl and o2 > HIDDEN_FACTOR * lvl2:
                    obs = o2 * lvl / lvl2
        # a badly conditioned realization (cond(T) = 1e6) can put a visible mode below this level too:
        # its L B is then smaller than what eps-rounding of B moves it, i.e. the data cannot tell it
        # from a hidden one; that only skips the LMI, the verdict rests on the exact checks
        out.append((c.center, ctr, obs, float(lvl)))
    return out
