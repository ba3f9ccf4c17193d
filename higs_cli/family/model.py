"""The family model: the nominal plant's real modes, each with scale intervals, and its members.

Mode k of the nominal plant, in the real modal coordinates of
:func:`higs_cli.ni.scaling.modal_coordinates`, is a block ``(A_k, B_k, C_k)``: 2x2 with eigenvalues
``sigma +- j omega_d`` (``omega_n = |lambda|``, ``zeta = -sigma / omega_n``) or 1x1 (a real pole). A
member with scales ``(a, b, g)`` of mode k has

    A_k' = sigma' I + (omega_d' / omega_d) (A_k - sigma I),   B_k' = B_k,   C_k' = g C_k,

with ``omega_n' = a omega_n``, ``zeta' = b zeta`` (``sigma' = -zeta' omega_n'``, ``omega_d' = omega_n'
sqrt(1 - zeta'^2)``; ``A_k - sigma I`` squares to ``-omega_d^2 I``, so A_k' has the eigenvalues
``sigma' +- j omega_d'`` in any basis). Its transfer function is

    G_k'(s) = g [(s - sigma') R1 + omega_d' RJ] / (s^2 + 2 zeta' omega_n' s + omega_n'^2),
    R1 = C_k B_k,   RJ = C_k (A_k - sigma I) B_k / omega_d,

(basis independent). A real pole ``lambda`` becomes ``a lambda`` with ``C_k' = g C_k``; damping does
not apply to it. Members are block diagonal in these coordinates: the modal model of the nominal
plant (its off-block round-off is dropped and reported as ``modal_residual``).

Every mode has its own parameters, varied independently. Modes whose basis is ill-conditioned
(repeated or nearly repeated poles, ``cond(T) > 1e8``) are refused: give ``members:`` instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from higs_cli.errors import InputError
from higs_cli.plant import Plant

FIELDS = ("frequency", "damping", "gain")


@dataclass(frozen=True)
class Mode:
    """One real mode of the nominal plant (plant units, rad/s)."""

    number: int  # 1 = lowest natural frequency
    A: np.ndarray  # 2x2 or 1x1 block
    B: np.ndarray
    C: np.ndarray
    omega_n: float
    zeta: float  # 0 for a real pole
    R1: np.ndarray  # C_k B_k
    RJ: np.ndarray  # C_k (A_k - sigma I) B_k / omega_d (zeros for a real pole)

    @property
    def oscillatory(self) -> bool:
        return self.A.shape[0] == 2


@dataclass(frozen=True)
class Family:
    """A family of plants: intervals on modal scales of a nominal plant, or a list of member plants.

    ``box[k]`` is ``((a_lo, a_hi), (b_lo, b_hi), (g_lo, g_hi))`` for mode ``k`` (frequency, damping and
    gain scales; ``(1, 1)`` where none is given).
    """

    name: str
    source: str
    nominal: Plant
    kind: str  # "modes" or "members"
    modes: tuple[Mode, ...] = ()
    box: tuple[tuple[tuple[float, float], ...], ...] = ()
    members: tuple[Plant, ...] = ()
    modal_residual: float = 0.0  # relative off-block part of the nominal A in modal coordinates
    spec: dict = field(default_factory=dict)  # the intervals as given (for the report)

    def widened(self, s: float) -> "Family":
        """The family with every interval widened by the factor ``s`` in log scale: [lo^s, hi^s]."""
        box = tuple(tuple((lo ** s, hi ** s) for lo, hi in b) for b in self.box)
        return replace(self, box=box)

    @property
    def max_damping_widening(self) -> float:
        """The largest widening factor that keeps every mode underdamped (zeta' < 1)."""
        out = np.inf
        for md, b in zip(self.modes, self.box):
            hi = b[1][1]
            if md.oscillatory and md.zeta > 0 and hi > 1:
                out = min(out, np.log(1.0 / md.zeta) / np.log(hi))
        return float(out)


def modal_modes(plant: Plant, src: str) -> tuple[tuple[Mode, ...], float]:
    """The nominal plant's real modes, sorted by natural frequency, and the modal residual."""
    from higs_cli.ni.scaling import modal_coordinates

    ss = plant.ss
    co = modal_coordinates(ss.A, ss.B, ss.C)
    if co.kind != "modal":
        raise InputError(src, "family.modes", "the plant has repeated or nearly repeated poles (no "
                         "well-conditioned real modal basis): give members: (plant files) instead")
    Am, Bm, Cm = co.transform(ss.A, ss.B, ss.C)
    mask = np.zeros(Am.shape, bool)
    raw = []
    for blk in co.blocks:
        idx = np.asarray(blk)
        mask[np.ix_(idx, idx)] = True
        Ak, Bk, Ck = Am[np.ix_(idx, idx)], Bm[idx], Cm[:, idx]
        if idx.size == 2:
            sigma = 0.5 * np.trace(Ak)
            wd2 = np.linalg.det(Ak) - sigma ** 2
            if not wd2 > 0:
                raise InputError(src, "family.modes", "a 2x2 modal block has real poles (nearly repeated real "
                                 "poles): give members: instead")
            wd = float(np.sqrt(wd2))
            wn = float(np.sqrt(sigma ** 2 + wd2))
            raw.append((wn, Ak, Bk, Ck, -sigma / wn, Ck @ Bk, Ck @ (Ak - sigma * np.eye(2)) @ Bk / wd))
        else:
            lam = float(Ak[0, 0])
            raw.append((abs(lam), Ak, Bk, Ck, 0.0, Ck @ Bk, np.zeros((Ck.shape[0], Bk.shape[1]))))
    raw.sort(key=lambda r: r[0])
    modes = tuple(Mode(i + 1, r[1], r[2], r[3], r[0], r[4], r[5], r[6]) for i, r in enumerate(raw))
    res = float(np.linalg.norm(np.where(mask, 0.0, Am)) / max(np.linalg.norm(Am), 1e-300))
    return modes, res


def make_family(spec) -> Family:
    """Resolve a :class:`higs_cli.io.family_files.FamilySpec` into a :class:`Family`.

    Raises
    ------
    InputError
        A mode number beyond the plant's modes, a damping interval that makes a mode overdamped, a
        plant that is not stable with damped modes, or one without a well-conditioned modal basis.
    """
    nom, src = spec.nominal, spec.source
    if spec.kind == "members":
        return Family(nom.name, src, nom, "members", members=spec.members)
    modes, res = modal_modes(nom, src)
    if any(md.A.shape[0] == 1 and md.A[0, 0] >= 0 or md.oscillatory and not md.zeta > 0 for md in modes):
        raise InputError(src, "family.modes", "every mode of the nominal plant must be damped (poles in the open "
                         "left half-plane): scales of undamped or unstable modes are not covered")
    base = {k: spec.all_modes.get(k, (1.0, 1.0)) for k in FIELDS}
    per = [dict(base) for _ in modes]
    for i, (num, ranges) in enumerate(spec.per_mode):
        if num > len(modes):
            raise InputError(src, f"family.modes.per_mode[{i}].mode", f"expected a mode number 1 to {len(modes)} "
                             f"(the plant has {len(modes)} modes), got {num}")
        per[num - 1].update(ranges)
    box = tuple(tuple(p[k] for k in FIELDS) for p in per)
    for md, b in zip(modes, box):
        if md.oscillatory and not b[1][1] * md.zeta < 1:
            raise InputError(src, "family.modes", f"the damping scale {b[1][1]:g} makes mode {md.number} "
                             f"(zeta = {md.zeta:.4g}) overdamped: expected a scale below {1 / md.zeta:.6g}")
    spec_out = {"all": {k: list(v) for k, v in spec.all_modes.items()},
                "per_mode": [{"mode": n, **{k: list(v) for k, v in r.items()}} for n, r in spec.per_mode]}
    return Family(nom.name, src, nom, "modes", modes, box, modal_residual=res, spec=spec_out)


def member_blocks(md: Mode, a: float, b: float, g: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A_k', B_k, C_k') of mode ``md`` with scales (a, b, g)."""
    if not md.oscillatory:
        return a * md.A, md.B, g * md.C
    sigma = 0.5 * np.trace(md.A)
    wd = md.omega_n * np.sqrt(1.0 - md.zeta ** 2)
    wn2, z2 = a * md.omega_n, b * md.zeta
    wd2 = wn2 * np.sqrt(1.0 - z2 ** 2)
    A2 = -z2 * wn2 * np.eye(2) + (wd2 / wd) * (md.A - sigma * np.eye(2))
    return A2, md.B, g * md.C


def member_plant(fam: Family, params: np.ndarray, name: str | None = None) -> Plant:
    """The member with scales ``params[k] = (a, b, g)`` of mode k, block diagonal (modal coordinates)."""
    from scipy.linalg import block_diag

    blocks = [member_blocks(md, *map(float, p)) for md, p in zip(fam.modes, np.asarray(params, float))]
    A = block_diag(*[b[0] for b in blocks])
    B = np.vstack([b[1] for b in blocks])
    C = np.hstack([b[2] for b in blocks])
    return Plant.from_matrices(A, B, C, name=name or f"{fam.name}_member")


def nominal_params(fam: Family) -> np.ndarray:
    return np.ones((len(fam.modes), 3))


def draw_members(fam: Family, count: int, seed: int) -> np.ndarray:
    """``count`` parameter sets drawn uniformly (log-uniform for each scale) from the box, fixed seed."""
    rng = np.random.default_rng(seed)
    lo = np.log(np.array([[iv[0] for iv in b] for b in fam.box]))
    hi = np.log(np.array([[iv[1] for iv in b] for b in fam.box]))
    return np.exp(lo[None] + (hi - lo)[None] * rng.random((count,) + lo.shape))


def corners(fam: Family, limit: int = 4096) -> np.ndarray:
    """Every corner of the box (the first ``limit`` when there are more), varying parameters only."""
    ends = []
    for b in fam.box:
        for lo, hi in b:
            ends.append((lo, hi) if hi > lo else (lo,))
    total = int(np.prod([len(e) for e in ends]))
    out = []
    for i in range(min(total, limit)):
        v, j = [], i
        for e in ends:
            v.append(e[j % len(e)])
            j //= len(e)
        out.append(v)
    return np.asarray(out, float).reshape(len(out), len(fam.modes), 3)
