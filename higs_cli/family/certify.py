"""The family certificates: NI for every member, and the loop certificate for every member.

Loop (continuous engine), modal family: common multipliers (tau, nu) for every member, proved by
:func:`higs_cli.family.bound.lower_bound` over the whole frequency axis. Every member's A is Hurwitz by
construction (each mode keeps zeta' > 0), so the certificate of docs/loop_certificate_proof.md
(sections 1.3-1.5: A Hurwitz and He Z(jw) > 0 on [0, inf]) holds for every member, and with it every
member's gain-mode loop A + s B K C is Hurwitz for s in [0, 1] (section 1.5). The gain-mode search here
is a diagnosis, not part of the proof: a member whose gain-mode loop is unstable can never be certified.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from higs_cli.family.bound import ModeHat, lower_bound
from higs_cli.family.model import Family, corners, member_plant, nominal_params
from higs_cli.verdicts import FamilyVerdict, LoopVerdict, is_ni

_EPS = np.finfo(float).eps
SCALE_STEPS = 3  # bisection steps for the largest widening of the intervals
WIDEN_BUDGET = 1e8  # interval evaluations per widened family (undecided counts as not proved)
GAIN_SCAN = 201  # points per parameter in the gain-mode search
ROBUST_CORNERS, ROBUST_DRAWS, ROBUST_GRID = 64, 16, 240  # the sample and grid of the common-multiplier search


@dataclass(frozen=True)
class Member:
    """A member of a modal family (scales per mode), or a member plant file."""

    label: str
    params: list | None  # [[a, b, g] per mode] for a modal family
    margin: float | None  # lambda_min He Z at at_rad_s with the family multipliers (None: not evaluated)
    at_rad_s: float | None
    gain_mode_abscissa_rad_s: float | None = None
    verdict: str | None = None  # a member file's own verdict


@dataclass(frozen=True)
class FamilyResult:
    """The verdict on a family (``family`` in the JSON)."""

    plant: str
    kind: str  # modes / members
    question: str  # negative_imaginary / loop
    family_verdict: str
    reason: str
    members_checked: int
    worst_member: Member | None
    margin_lower_bound: float | None  # rigorous: min over the family and [0, inf] of lambda_min He Z (normalized)
    multipliers: dict | None  # {tau, nu_s}
    largest_interval_scale: float | None  # intervals [lo^s, hi^s] certified up to s (checked, see docs)
    scales_checked: tuple = ()
    modes: tuple = ()  # per mode: number, omega_n_rad_s, zeta, intervals
    notes: tuple = ()
    modal_residual: float | None = None
    members: tuple = ()  # members families: one Member per file
    evidence: dict = field(default_factory=dict)


# ---------------------------------------------------------------- helpers
def _hat_modes(fam: Family, w0: float) -> list[ModeHat]:
    return [ModeHat(md.omega_n / w0, md.zeta, md.R1 / w0, md.RJ / w0, md.oscillatory) for md in fam.modes]


def _box(fam: Family) -> np.ndarray:
    return np.asarray(fam.box, float)


def _mode_rows(fam: Family) -> tuple:
    return tuple({"mode": md.number, "omega_n_rad_s": md.omega_n, "zeta": md.zeta if md.oscillatory else None,
                  "kind": "oscillatory" if md.oscillatory else "real_pole",
                  "frequency": list(b[0]), "damping": list(b[1]) if md.oscillatory else None, "gain": list(b[2])}
                 for md, b in zip(fam.modes, fam.box))


def gain_mode_abscissa(fam: Family, params: np.ndarray, k_h: np.ndarray) -> float:
    """Largest real part (rad/s) of eig(A + B K C) of the member with ``params``."""
    ss = member_plant(fam, params).ss
    return float(np.max(np.linalg.eigvals(ss.A + ss.B @ np.diag(k_h) @ ss.C).real))


def worst_gain_mode(fam: Family, k_h: np.ndarray) -> tuple[np.ndarray, float]:
    """The member with the largest gain-mode abscissa found: the corners, then per mode and parameter a
    scan of GAIN_SCAN points (others nominal), then a local refinement of the best parameter. A search,
    not a proof (the proof of the family certificate implies gain-mode stability, section 1.5)."""
    from scipy.optimize import minimize_scalar

    best_p, best = nominal_params(fam), gain_mode_abscissa(fam, nominal_params(fam), k_h)
    for p in corners(fam, 256):
        v = gain_mode_abscissa(fam, p, k_h)
        if v > best:
            best_p, best = p, v
    where = None
    for k, b in enumerate(fam.box):
        for j, (lo, hi) in enumerate(b):
            if not hi > lo:
                continue
            grid = np.linspace(lo, hi, GAIN_SCAN)
            for x in grid:
                p = nominal_params(fam)
                p[k, j] = x
                v = gain_mode_abscissa(fam, p, k_h)
                if v > best:
                    best_p, best, where = p, v, (k, j, (hi - lo) / (GAIN_SCAN - 1), lo, hi)
    if where is not None:
        k, j, step, lo, hi = where
        x0 = best_p[k, j]

        def f(x):
            p = best_p.copy()
            p[k, j] = x
            return -gain_mode_abscissa(fam, p, k_h)

        r = minimize_scalar(f, bounds=(max(lo, x0 - step), min(hi, x0 + step)), method="bounded",
                            options={"xatol": 1e-10 * max(abs(x0), 1.0)})
        if -r.fun > best:
            best_p = best_p.copy()
            best_p[k, j] = r.x
            best = -float(r.fun)
    return best_p, best


def _tol(modes: list[ModeHat], tau, k, nu_hat) -> float:
    size = max(float(np.max(tau)), float(np.max(np.abs(nu_hat))) * max(np.linalg.norm(md.R1) for md in modes), 1e-300)
    return 1e3 * (len(modes) * 2 + tau.size) * _EPS * size


def robust_multipliers(fam: Family, k_h: np.ndarray, w0: float, extra=()) -> tuple | None:
    """Common multipliers (tau, nu_hat) maximizing the smallest lambda_min He Z over a frequency grid and
    a sample of members: the nominal, the corners (at most ROBUST_CORNERS), ROBUST_DRAWS drawn members
    (seed 0) and ``extra``. A candidate for the proof (:func:`higs_cli.family.bound.lower_bound` decides),
    never a proof itself; None when the grid admits no positive margin or the solver fails."""
    from higs_cli.family.model import draw_members
    from higs_cli.lti import freqresp
    from higs_cli.loop.multipliers import SOLVED, grid_block, infinity_block
    from higs_cli.loop.sdp import maximize_margin

    m = k_h.size
    box = _box(fam)
    wn = np.array([md.omega_n for md in fam.modes])
    lo, hi = np.min(wn * box[:, 0, 0]), np.max(wn * box[:, 0, 1])
    w = np.unique(np.concatenate([[0.0], np.geomspace(1e-3 * lo, 1e2 * hi, ROBUST_GRID // 2),
                                  np.linspace(0.9 * lo, 1.1 * hi, ROBUST_GRID // 2)]))
    pts = [nominal_params(fam), *corners(fam, ROBUST_CORNERS), *draw_members(fam, ROBUST_DRAWS, 0), *extra]
    blocks = []
    for p in pts:  # frequencies in rad/s; with w_hat = w / w0, j w N G = j w_hat N_hat G and C B -> C B / w0
        ss = member_plant(fam, p).ss
        blocks += [grid_block(freqresp(ss, w), w / w0, k_h), infinity_block((ss.C @ ss.B) / w0)]
    sol = maximize_margin(blocks, np.zeros(2 * m), np.concatenate([np.ones(m), np.full(m, 1e9)]), t_max=1.0)
    if sol.status not in SOLVED or not sol.t > 0 or not np.all(np.isfinite(sol.v)):
        return None
    v = np.clip(sol.v, 0.0, None)
    return v[:m].copy(), v[m:].copy()


def _candidates(fam: Family, k_h: np.ndarray, w0: float):
    """Multiplier candidates (tau, nu_hat): the common multipliers of a sample of members first, then
    the nominal certificate's."""
    from higs_cli.loop.continuous import multipliers_spr
    from higs_cli.loop.problem import loop_data

    rm = robust_multipliers(fam, k_h, w0)
    if rm is not None:
        yield rm[0], rm[1], "members sampled on a grid"
    data = loop_data(fam.nominal.ss, fam.source)
    out = multipliers_spr(data, k_h)
    if out.spr_ok:
        yield np.asarray(out.grid.tau, float), np.asarray(out.grid.nu_hat, float) / data.w0 * w0, "nominal plant"


def _member_multipliers(fam: Family, params: np.ndarray, k_h: np.ndarray, w0: float):
    from higs_cli.loop.continuous import multipliers_spr
    from higs_cli.loop.problem import loop_data

    data = loop_data(member_plant(fam, params).ss)
    out = multipliers_spr(data, k_h)
    if not out.spr_ok:
        return None
    return np.asarray(out.grid.tau, float), np.asarray(out.grid.nu_hat, float) / data.w0 * w0


def _decide(fam: Family, k_h: np.ndarray, rounds: int = 4, first=None, budget: float = 4e8):
    """(proved, BoundOutcome of the last try, (tau, nu_hat) proved or last tried, source, tries, w0).

    ``first``: multipliers (tau, nu_hat) to try before any other (the widening reuses those proved at 1)."""
    w0 = max(md.omega_n for md in fam.modes)
    modes = _hat_modes(fam, w0)
    box = _box(fam)
    tried = []
    last = None
    lazy = _candidates(fam, k_h, w0)  # a generator: its multiplier searches run only when reached
    cands = [(first[0], first[1], "proved for the given intervals")] if first is not None else []
    i = 0
    while len(tried) < rounds:
        if i == len(cands):
            nxt = next(lazy, None)
            if nxt is None:
                break
            cands.append(nxt)
        tau, nu_hat, src = cands[i]
        i += 1
        out = lower_bound(modes, box, tau, k_h, nu_hat, tol=_tol(modes, tau, k_h, nu_hat), budget=budget)
        tried.append(src)
        last = (out, tau, nu_hat, src)
        if out.proved:
            return True, out, (tau, nu_hat), src, tried, w0
        nxt = next(lazy, None) if len(tried) < rounds else None  # sampled and nominal before witnesses
        if nxt is not None:
            cands.insert(i, nxt)
        if out.witness is not None and out.witness[0] is not None:
            mm = _member_multipliers(fam, out.witness[0], k_h, w0)
            if mm is not None:
                cands.append((mm[0], mm[1], f"worst member found ({len(tried)})"))
    if last is None:
        return False, None, None, "", tried, w0
    out, tau, nu_hat, src = last
    return False, out, (tau, nu_hat), src, tried, w0


# ---------------------------------------------------------------- the loop certificate
def certify_family_loop(fam: Family, controller, *, interval_scale: bool = True, budget: float = 4e8) -> FamilyResult:
    """The continuous loop certificate for every member of ``fam`` with the HIGS ``controller``.

    Parameters
    ----------
    fam : Family
        A modal family (intervals) or a members family (plant files).
    controller : Controller
        A ``higs`` or ``multi_higs`` controller, one gain per channel.
    interval_scale : bool
        Also search the largest widening ``s`` of every interval (``[lo^s, hi^s]``) still certified.
    budget : float
        Interval evaluations per multiplier pair tried (memory and time grow with it); past it the
        verdict is ``undecided``.

    Returns
    -------
    FamilyResult
        ``family_verdict`` certified / not_certified / undecided (members: certified_on_measured_band when
        every member file is FRD-only and certified on its band).
    """
    k_h = np.asarray(controller.k_h, float)
    if fam.kind == "members":
        return _members_loop(fam, controller)
    gp, gabs = worst_gain_mode(fam, k_h)
    if gabs >= 0:  # no certificate exists for that member: nothing to search
        proved, out, mult, src, tried, w0 = False, None, None, "", [], max(md.omega_n for md in fam.modes)
    else:
        proved, out, mult, src, tried, w0 = _decide(fam, k_h, budget=budget)
    notes = [f"multipliers tried: {', '.join(tried) or 'none'}"]
    if fam.modal_residual > 0:
        notes.append(f"members are block diagonal in the nominal plant's modal coordinates (off-block part "
                     f"{fam.modal_residual:.2g} of ||A|| dropped)")
    mult_out = None if mult is None else {"tau": list(map(float, mult[0])), "nu_s": list(map(float, mult[1] / w0))}
    worst = None
    if gabs >= 0:
        verdict = FamilyVerdict.NOT_CERTIFIED
        reason = (f"the member {np.round(gp, 6).tolist()} has an unstable gain-mode loop A + B K C (abscissa "
                  f"{gabs:.4g} rad/s): no certificate exists for it")
        worst = Member("gain-mode unstable", gp.tolist(), None, None, gabs)
    elif proved:
        verdict = FamilyVerdict.CERTIFIED
        reason = ""
    elif out is not None and out.refuted:
        verdict = FamilyVerdict.NOT_CERTIFIED
        reason = f"no common multipliers found: each pair tried fails for a member ({out.reason})"
    elif out is None:  # no candidate: the nominal loop's own multiplier search failed
        verdict = FamilyVerdict.NOT_CERTIFIED
        reason = "the nominal plant's loop has no multipliers (its own certificate fails)"
    else:
        verdict = FamilyVerdict.UNDECIDED
        reason = out.reason
    if worst is None and out is not None and out.witness is not None and out.witness[0] is not None:
        pw, wh, val = out.witness
        worst = Member("smallest He Z found", np.asarray(pw).tolist(), val, wh * w0,
                       gain_mode_abscissa(fam, pw, k_h))
    scale, checked = None, ()
    if interval_scale and verdict != FamilyVerdict.UNDECIDED:
        scale, checked = largest_interval_scale(fam, k_h, mult if proved else None)
    return FamilyResult(fam.name, "modes", "loop", verdict, reason, int(out.intervals if out else 0), worst,
                        out.lower_bound if proved else None, mult_out, scale, checked, _mode_rows(fam),
                        tuple(notes), fam.modal_residual,
                        evidence={"multipliers_from": src, "intervals": out.intervals if out else 0,
                                  "interval_evaluations": out.evaluations if out else 0,
                                  "gain_mode_worst_abscissa_rad_s": gabs, "gain_mode_worst_member": gp.tolist()})


def family_holds(fam: Family, k_h: np.ndarray, first=None) -> bool:
    """The frequency condition proved for every member of ``fam`` (common multipliers, ``first`` tried first)."""
    return bool(_decide(fam, k_h, rounds=1 if first is not None else 2, first=first, budget=WIDEN_BUDGET)[0])


def largest_interval_scale(fam: Family, k_h: np.ndarray, proved_mult=None) -> tuple[float | None, tuple]:
    """Bisection on s (intervals [lo^s, hi^s]): the largest s at which the family certificate was proved.

    Only for intervals that contain 1 (None otherwise). ``proved_mult``: the multipliers proved at s = 1
    (None: not certified at 1, search s < 1). A larger
    family contains every smaller one (the widened intervals are nested), so a proof at s covers every
    s' <= s; the points checked are in ``scales_checked`` ((s, proved) pairs).
    """
    if any(not lo <= 1.0 <= hi for b in fam.box for lo, hi in b):
        return None, ()  # [lo^s, hi^s] is nested in s only for intervals that contain 1
    cap = min(fam.max_damping_widening * (1 - 1e-9), 64.0)
    checked = []
    holds_at_1 = proved_mult is not None
    if holds_at_1:
        lo, hi = 1.0, None
        s = 2.0
        while s < cap:
            ok = family_holds(fam.widened(s), k_h, proved_mult)
            checked.append((s, ok))
            if not ok:
                hi = s
                break
            lo, s = s, 2 * s
        if hi is None:
            hi = cap
    else:
        lo, hi = 0.0, 1.0
    for _ in range(SCALE_STEPS):
        mid = 0.5 * (lo + hi)
        ok = family_holds(fam.widened(mid), k_h, proved_mult)
        checked.append((mid, ok))
        if ok:
            lo = mid
        else:
            hi = mid
    return (lo if lo > 0 else None), tuple(checked)


def _members_loop(fam: Family, ctrl) -> FamilyResult:
    from higs_cli.loop.core import certify_loop

    rows, worst = [], None
    for p in fam.members:
        c = certify_loop(p, ctrl, engine="continuous", gain_range=False)
        row = Member(p.name, None, c.spr_margin, c.spr_margin_at_rad_s, None, str(c.verdict))
        rows.append(row)
        if row.margin is not None and (worst is None or worst.margin is None or row.margin < worst.margin):
            worst = row
    verdicts = {r.verdict for r in rows}
    notes = []
    if verdicts == {LoopVerdict.CERTIFIED}:
        v, reason = FamilyVerdict.CERTIFIED, ""
    elif verdicts <= {LoopVerdict.CERTIFIED, LoopVerdict.CERTIFIED_ON_MEASURED_BAND}:
        v = FamilyVerdict.CERTIFIED_ON_MEASURED_BAND
        reason = ("every member holds on its measured band only: He Z > 0 at the measured points of the FRD "
                  "members; nothing is known between or outside the points")
        notes.append("certified on the measured band only (FRD members)")
    elif LoopVerdict.NOT_CERTIFIED in verdicts:
        v, reason = FamilyVerdict.NOT_CERTIFIED, "a member's loop certificate fails"
    else:
        v, reason = FamilyVerdict.UNDECIDED, "a member's loop certificate is undecided"
    return FamilyResult(fam.name, "members", "loop", v, reason, len(rows), worst, None, None, None,
                        notes=tuple(notes), members=tuple(rows))


# ---------------------------------------------------------------- NI of every member
def collocated_psd(fam: Family, rel: float = 1e-9) -> tuple[bool, str]:
    """Is every mode collocated with a PSD residue (R1 = C_k B_k = 0 and RJ symmetric PSD for a 2x2 mode,
    C_k B_k symmetric PSD for a real pole), to ``rel`` of the residue's size?"""
    for md in fam.modes:
        R = md.RJ if md.oscillatory else md.R1
        size = max(np.linalg.norm(R), np.linalg.norm(md.R1), 1e-300)
        if md.oscillatory and np.linalg.norm(md.R1) > rel * size:
            return False, f"mode {md.number} has C_k B_k != 0 (a velocity-like residue)"
        if np.linalg.norm(R - R.T) > rel * size:
            return False, f"mode {md.number} has a non-symmetric residue"
        if np.linalg.eigvalsh(0.5 * (R + R.T))[0] < -rel * size:
            return False, f"mode {md.number} has an indefinite residue"
    return True, ""


def certify_family_ni(fam: Family, samples: int = 64, seed: int = 0) -> FamilyResult:
    """NI for every member of ``fam``.

    A modal family whose modes are collocated with PSD residues is NI for every positive frequency,
    damping (zeta' < 1) and gain scale (docs/families.md, the NI theorem of the family): certified.
    Otherwise each member file (members) or the corners and ``samples`` drawn members (modes) are
    certified one by one: any member not NI gives ``not_certified``; for a modal family with every
    sampled member NI nothing is proved between the samples (``undecided``).
    """
    from higs_cli.family.model import draw_members
    from higs_cli.ni import certify

    if fam.kind == "members":
        rows = [Member(p.name, None, None, None, None, str(certify(p).verdict)) for p in fam.members]
        ok = all(is_ni(r.verdict) for r in rows)
        bad = [r for r in rows if not is_ni(r.verdict)]
        v = FamilyVerdict.CERTIFIED if ok else FamilyVerdict.NOT_CERTIFIED
        return FamilyResult(fam.name, "members", "negative_imaginary", v, "" if ok else f"member {bad[0].label} is {bad[0].verdict}",
                            len(rows), bad[0] if bad else None, None, None, None, members=tuple(rows))
    ok, why = collocated_psd(fam)
    if ok:
        return FamilyResult(fam.name, "modes", "negative_imaginary", FamilyVerdict.CERTIFIED, "", 0, None, None, None, None,
                            modes=_mode_rows(fam), notes=("every mode is collocated with a PSD residue: NI for every "
                                                          "positive scaling (docs/families.md)",),
                            modal_residual=fam.modal_residual)
    pts = np.concatenate([corners(fam, 64), draw_members(fam, samples, seed)])
    for p in pts:
        r = certify(member_plant(fam, p))
        if not is_ni(r.verdict):
            return FamilyResult(fam.name, "modes", "negative_imaginary", FamilyVerdict.NOT_CERTIFIED, f"a member is {r.verdict} ({why})",
                                len(pts), Member("not NI", p.tolist(), None, None, None, str(r.verdict)), None, None,
                                None, modes=_mode_rows(fam), modal_residual=fam.modal_residual)
    return FamilyResult(fam.name, "modes", "negative_imaginary", FamilyVerdict.UNDECIDED,
                        f"{why}: the {len(pts)} members checked are NI, nothing is proved between them", len(pts), None,
                        None, None, None, modes=_mode_rows(fam), modal_residual=fam.modal_residual)
