"""Robust design for a family of plants (``higs design PLANT --family``; docs/families.md, "Robust design").

K_h: the nominal design's K_h (:func:`higs_cli.synthesis.core.design_controller` on the nominal plant),
scaled by ``c`` in (0, 1] until the family loop certificate (:func:`higs_cli.family.certify_family_loop`:
the continuous loop, every omega_h, every member) holds: ``c = 1`` first, then :data:`BISECTION_STEPS`
bisection steps on (0, 1), keeping the largest ``c`` proved (undecided, past the certificate's own evaluation
budget at c = 1 and :data:`BISECTION_BUDGET` below, counts as not proved). No ``c`` proved:
nothing is delivered.

omega_h: the nominal design's sweep (its grid rule around k_h times the first resonances, refinement
and sensitivity runs, scenario, sample rate, delay and batch kernel) at the scaled K_h, each point scored
by its worst case over the simulated members: the nominal plant, every corner of the box (at most
:data:`CORNER_LIMIT`) and ``draws`` members drawn log-uniformly with a fixed ``seed``. A point where
any member does not settle (or diverges) is rejected, so it can never be chosen (worse than any point
that settles every member); ties of the worst-case settling go to the lower worst-case IAE.

The delivered controller is then designed once more with these gains and omega_h fixed (the same
guarantees, checks and delivered run as any design), and every member is simulated with it through
:func:`higs_cli.sim.simulate` (the engine of ``higs simulate``): the spread and the worst member are from
those runs. The family certificate is rigorous; the settling figures are sampled (the members simulated).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from higs_cli.controller import Controller
from higs_cli.errors import ArgumentError, InputError, NegativeResult
from higs_cli.family import Family, FamilyResult, certify_family_loop, draw_members, member_plant
from higs_cli.family.model import corners
from higs_cli.plant import Plant
from higs_cli.synthesis.options import DesignOptions
from higs_cli.synthesis.result import Delivered, DesignResult, SweepOutcome
from higs_cli.synthesis.sweep import Progress
from higs_cli.verdicts import FamilyVerdict

BISECTION_STEPS = 6     # c resolved to 1/64 of (0, 1]: at most 7 family certificates
CORNER_LIMIT = 256      # corners of the box simulated (all of them up to 8 varied parameters)
DRAWS = 16              # members drawn at random from the box
SEED = 0
# Interval evaluations per multiplier pair of each family certificate. c = 1 (the nominal K_h) gets the
# certificate's own budget, as `higs certify --family --controller`: a K_h that command certifies is never
# scaled down (the MEMS family needs about 1.5e8). The bisection's scales get a smaller one: near the
# largest certified scale the bound subdivides without end and its memory grows with the evaluations
# (spillover_hf +-5 %, c = 0.875: about 1.1 GB at 1e7, 60 bytes each); past it a scale counts as not proved.
BISECTION_BUDGET = 2e6


@dataclass(frozen=True)
class MemberRun:
    """One simulated member with the delivered controller (``higs_cli.sim.simulate``, the design's scenario)."""

    label: str                      # "nominal", "corner 3", "draw 7", or a member file's plant name
    params: list | None             # [[a, b, g] per mode] (modal family); None for the nominal plant / a member file
    worst_settling_s: float | None  # worst output's 2 % settling (Delivered.worst_settling_s); None: not settled
    outputs: tuple[dict[str, Any], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"label": self.label, "params": self.params, "worst_settling_s": self.worst_settling_s,
                "settled": self.worst_settling_s is not None, "outputs": [dict(r) for r in self.outputs]}


@dataclass(frozen=True)
class FamilyDesign:
    """How the robust design chose K_h and omega_h, and the delivered controller over the family.

    ``certificate`` is the family loop certificate of the delivered K_h (continuous loop, every omega_h);
    ``gain_scale`` the ``c`` with delivered K_h = c x the nominal design's K_h; ``members`` every member
    simulated with the delivered controller, ``worst`` the index of the worst (an unsettled member is
    worst; ties go to the first in the order nominal, corners, draws).
    """

    family: str
    source: str
    kind: str                                   # "modes" | "members"
    certificate: FamilyResult
    gain_scale: float
    nominal_k_h: tuple[float, ...]
    bisection: tuple[tuple[float, str], ...]    # (c, family_verdict) in the order tried
    bisection_steps: int
    corners: int
    draws: int
    seed: int
    members: tuple[MemberRun, ...]
    worst: int
    settings: dict[str, Any]                    # engine, sample rate, delay, scenario of every member run
    worst_plant: Plant = field(compare=False, repr=False, default=None)
    worst_run: Delivered = field(compare=False, repr=False, default=None)

    @property
    def worst_member(self) -> MemberRun:
        return self.members[self.worst]

    @property
    def worst_settling_s(self) -> float | None:
        """The worst-case settling over the members simulated (None: a member did not settle)."""
        return self.worst_member.worst_settling_s

    @property
    def spread(self) -> dict[str, Any]:
        """min / median / max of the members' settling (over those that settled) and the count that did not."""
        v = np.array([m.worst_settling_s for m in self.members if m.worst_settling_s is not None], float)
        stats = {} if v.size == 0 else {"min_s": float(np.min(v)), "median_s": float(np.median(v)),
                                        "max_s": float(np.max(v))}
        return {**stats, "members": len(self.members), "not_settled": len(self.members) - int(v.size)}

    def to_dict(self) -> dict[str, Any]:
        from higs_cli.io.serialize import to_jsonable

        c = self.certificate
        return {"family": self.family, "source": self.source, "kind": self.kind,
                "family_verdict": c.family_verdict, "margin_lower_bound": c.margin_lower_bound,
                "multipliers": c.multipliers, "certificate": to_jsonable(c),
                "gain_scale": self.gain_scale, "nominal_k_h": list(self.nominal_k_h),
                "bisection": {"steps": self.bisection_steps,
                              "tried": [{"c": s, "family_verdict": v} for s, v in self.bisection]},
                "members_simulated": {"nominal": 1, "corners": self.corners, "draws": self.draws, "seed": self.seed,
                                      "total": len(self.members)},
                "worst_member": {"index": self.worst, **self.worst_member.to_dict()},
                "worst_settling_s": self.worst_settling_s, "spread": self.spread,
                "settings": dict(self.settings), "members": [m.to_dict() for m in self.members]}


@dataclass(frozen=True)
class WorstCase:
    """The batch kernel's arrays over several plants, reduced to the worst member per run and output."""

    settling_time_s: np.ndarray
    overshoot_pct: np.ndarray
    iae: np.ndarray
    diverged: np.ndarray
    settled: np.ndarray


def worst_case(results: list[Any]) -> WorstCase:
    """Per run and output: the largest settling, overshoot and IAE over the members; settled only if
    every member settled, diverged if any did (the sweep's scoring then rejects the run)."""
    def stack(name: str) -> np.ndarray:
        return np.stack([np.asarray(getattr(r, name)) for r in results])

    return WorstCase(settling_time_s=np.max(stack("settling_time_s").astype(float), axis=0),
                     overshoot_pct=np.max(stack("overshoot_pct").astype(float), axis=0),
                     iae=np.max(stack("iae").astype(float), axis=0),
                     diverged=np.any(stack("diverged").astype(bool), axis=0),
                     settled=np.all(stack("settled").astype(bool), axis=0))


def family_members(fam: Family, draws: int, seed: int) -> tuple[list[tuple[str, list | None, Plant]], int]:
    """(label, params, plant) of every member simulated: the nominal plant as given, then the corners and
    ``draws`` drawn members (modal family; plants in the nominal's modal coordinates, with its
    implementation), or the member files (members family). Also the number of corners."""
    nom = fam.nominal
    out: list[tuple[str, list | None, Plant]] = [("nominal", None, nom)]
    if fam.kind == "members":
        for i, p in enumerate(fam.members):
            if p.ss is None:
                raise InputError(fam.source, f"family.members[{i}]", "robust design simulates every member: "
                                 f"expected a state-space model, {p.name} has FRD data only")
            out.append((p.name, None, p))
        return out, 0
    cs = corners(fam, CORNER_LIMIT)
    pts = [(f"corner {i + 1}", p) for i, p in enumerate(cs)]
    pts += [(f"draw {i + 1}", p) for i, p in enumerate(draw_members(fam, draws, seed))]
    for label, p in pts:
        plant = member_plant(fam, p, name=f"{fam.name}_{label.replace(' ', '')}")
        out.append((label, np.asarray(p, float).tolist(), dataclasses.replace(plant, implementation=nom.implementation)))
    return out, len(cs)


def _certify_gains(fam: Family, ctype: str, k_h, budget: float | None) -> FamilyResult:
    """The family loop certificate of the gains ``k_h`` (it holds for every omega_h: a placeholder is given);
    ``budget`` None: the certificate's own."""
    probe = Controller(type=ctype, k_h=tuple(float(k) for k in k_h), omega_h=(1.0,) * len(k_h))
    extra = {} if budget is None else {"budget": budget}
    return certify_family_loop(fam, probe, interval_scale=False, **extra)


def family_gain_scale(fam: Family, ctype: str, gains_at) -> tuple[float, FamilyResult, list[tuple[float, str]]]:
    """The largest ``c`` found in (0, 1] with ``gains_at(c)`` family-certified: c = 1, else bisection.

    Raises
    ------
    NegativeResult
        No ``c`` tried is certified.
    """
    tried = []
    res = _certify_gains(fam, ctype, gains_at(1.0), None)
    tried.append((1.0, str(res.family_verdict)))
    if res.family_verdict == FamilyVerdict.CERTIFIED:
        return 1.0, res, tried
    lo, hi, best = 0.0, 1.0, None
    for _ in range(BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        r = _certify_gains(fam, ctype, gains_at(mid), BISECTION_BUDGET)
        tried.append((mid, str(r.family_verdict)))
        if r.family_verdict == FamilyVerdict.CERTIFIED:
            lo, best = mid, r
        else:
            hi = mid
    if best is None:
        raise NegativeResult(f"{fam.name}: the family loop certificate holds for no scale c of the nominal design's "
                             f"K_h down to c = {hi:g} ({BISECTION_STEPS} bisection steps; at c = 1: {res.reason}): "
                             "robust design refused, nothing delivered")
    return lo, best, tried


def _check_family_budget(plant: Plant, ctype: str, options: DesignOptions, scenario: Any, implementation: Any,
                         members: int) -> None:
    """Refuse a family sweep past the design's work limit (every run is simulated for every member)."""
    from higs_cli.synthesis.budget import MAX_SWEEP_WORK, runs_bound, state_weight

    runs = runs_bound(plant, ctype, options)
    work = members * runs * float(scenario.duration_s) * float(implementation.sample_rate_hz) * \
        state_weight(plant.ss.n_states)
    if work > MAX_SWEEP_WORK:
        raise ArgumentError("family", f"the robust sweep simulates {members} members x up to {runs} runs: {work:.3g} "
                            f"lane-samples, at most {MAX_SWEEP_WORK:.0e} (fewer draws, grid points or refine rounds, "
                            "or a shorter scenario)")


def design_for_family(fam: Family, options: DesignOptions, *, certify_result: Any = None,
                      progress: Progress | None = None, draws: int = DRAWS, seed: int = SEED) -> DesignResult:
    """Design one HIGS controller for every member of ``fam`` (the core of ``higs_cli.design(..., family=...)``).

    Parameters
    ----------
    fam : Family
        A modal family (scale intervals) or a members family (plant files with models), of a nominal
        plant with a state-space model.
    options : DesignOptions
        As for the nominal design; ``omega_h`` fixes omega_h (no family sweep).
    certify_result : CertifyResult, optional
        The nominal plant's certify result (computed when not given).
    progress : callable(done, total, label), optional
        Called as the sweeps advance.
    draws, seed : int
        Members drawn at random from the box (log-uniform), and the seed of the draw.

    Returns
    -------
    DesignResult
        The delivered controller's design (guarantees and delivered run on the nominal plant), with
        ``sweep`` the family sweep (worst-case scores) and ``family`` a :class:`FamilyDesign`.

    Raises
    ------
    NegativeResult
        The nominal design fails, no scale of its K_h is family-certified, or no omega_h settles every member.
    ArgumentError
        cascade_higs (the family certificate is for one gain per channel), a bad ``draws``, a sweep past
        the work limit.
    """
    from higs_cli.ni import certify
    from higs_cli.synthesis.core import design_controller, lmi_dc_gain, time_domain_sweep
    from higs_cli.synthesis.sweep import robustness_warning

    plant = fam.nominal
    if plant.ss is None:
        raise InputError(fam.source, "state_space", "robust design simulates the members: expected a state-space model")
    if options.ctrl_type == "cascade_higs":
        raise ArgumentError("ctrl_type", "the family certificate covers higs and multi_higs (one gain per channel), "
                            "not cascade_higs")
    if isinstance(draws, bool) or not isinstance(draws, int) or not 0 <= draws <= 1000:
        raise ArgumentError("draws", f"expected a whole number of members from 0 to 1000, got {draws!r}")
    options.validate()
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    cr = certify_result if certify_result is not None else certify(plant)
    nominal = design_controller(plant, options, certify_result=cr, progress=progress)
    timings["nominal_design"] = time.perf_counter() - t0
    ctype = nominal.controller.type
    G0 = lmi_dc_gain(plant, cr)
    f_nom = nominal.lmi.gain_fraction

    def lmi_at(c: float):
        return nominal.lmi if c == 1.0 else nominal.lmi.with_fraction(G0, c * f_nom)

    t0 = time.perf_counter()
    c, cert, tried = family_gain_scale(fam, ctype, lambda s: lmi_at(s).k_h)
    timings["family_certificate"] = time.perf_counter() - t0
    lmi = lmi_at(c)
    scenario, implementation = nominal.scenario, nominal.controller.implementation
    members, n_corners = family_members(fam, draws, seed)
    fixed = dataclasses.replace(options, gain_fraction=lmi.gain_fraction)  # K_h fixed: only omega_h is swept
    t0 = time.perf_counter()
    sweep: SweepOutcome | None = None
    warnings: list[str] = []
    if options.omega_h is not None:
        omega = tuple(float(v) for v in options.omega_h)
    else:
        from higs_cli.sim.batch import sweep as batch_sweep

        _check_family_budget(plant, ctype, fixed, scenario, implementation, len(members))

        def family_batch(K: np.ndarray, W: np.ndarray) -> WorstCase:
            return worst_case([batch_sweep(p.ss, ctype, K, W, scenario, implementation) for _, _, p in members])

        def family_progress(done: int, total: int, label: str) -> None:
            progress(done, total, f"family ({len(members)} members): {label}")

        sweep = time_domain_sweep(plant, ctype, lmi, G0, fixed, scenario, implementation,
                                  None if progress is None else family_progress, family_batch)
        sweep = dataclasses.replace(sweep, context={**sweep.context, "family_members": len(members),
                                                    "score": f"worst case over {len(members)} members"})
        if sweep.chosen is None:
            counts = ", ".join(f"{n} {r}" for r, n in sweep.rejected_counts().items())
            raise NegativeResult(f"{fam.name}: no omega_h on the grid settles every one of the {len(members)} members "
                                 f"simulated at the family-certified K_h ({sweep.n_runs} points: {counts}); widen the "
                                 "grid or lengthen the scenario")
        omega = tuple(float(v) for v in sweep.omega_h[sweep.chosen])
        ridge = robustness_warning(float(sweep.scores[sweep.chosen]), sweep.robustness, sweep.metric)
        if ridge:
            warnings.append(ridge)
    timings["family_sweep"] = time.perf_counter() - t0
    # the delivered controller: the same design, gains and omega_h fixed, on the nominal sweep's scenario
    t0 = time.perf_counter()
    result = design_controller(plant, dataclasses.replace(fixed, omega_h=omega, scenario=scenario, adapt_scenario=False),
                               certify_result=cr)
    ctrl = result.controller
    if ctrl.implementation != implementation:  # the scenario fixes the stand-in rate: the same by construction
        raise RuntimeError(f"robust design: delivered implementation {ctrl.implementation} is not the sweep's "
                           f"{implementation}")
    if tuple(ctrl.k_h) != tuple(lmi.k_h):  # the LMI re-solved: certify the gains actually delivered
        cert = _certify_gains(fam, ctype, ctrl.k_h, None if c == 1.0 else BISECTION_BUDGET)
        tried.append((c, str(cert.family_verdict)))
        if cert.family_verdict != FamilyVerdict.CERTIFIED:
            raise NegativeResult(f"{fam.name}: the delivered K_h did not certify for the family again ({cert.reason})")
    timings["delivered_design"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    from higs_cli.synthesis.core import deliver

    rows: list[MemberRun] = []
    worst_run: Delivered | None = None
    for label, params, p in members:
        d = result.delivered if label == "nominal" else \
            deliver(p, ctrl, scenario, result.lmi, fixed, None, result.delivered.sample_rate_source)
        rows.append(MemberRun(label, params, d.worst_settling_s, d.outputs))
        if _worst_index(rows) == len(rows) - 1:  # keep the worst run's trajectories only (memory)
            worst_run = d
    timings["member_runs"] = time.perf_counter() - t0
    worst = _worst_index(rows)
    settings = {"simulate": "higs_cli.simulate(member, controller, scenario)", "engine": result.delivered.engine,
                "sample_rate_hz": implementation.sample_rate_hz, "delay_samples": implementation.delay,
                "sample_rate_source": result.delivered.sample_rate_source, "scenario": scenario.to_dict()}
    fd = FamilyDesign(fam.name, fam.source, fam.kind, cert, c, tuple(float(k) for k in nominal.controller.k_h),
                      tuple(tried), BISECTION_STEPS, n_corners, draws if fam.kind == "modes" else 0, seed,
                      tuple(rows), worst, settings, worst_plant=members[worst][2], worst_run=worst_run)
    notes = [_k_note(c, tried, cert), _omega_note(sweep, len(members), n_corners, fd)]
    notes += [n for n in nominal.notes if n.startswith("scenario slowed") or "decay time" in n]
    if fd.worst_settling_s is None:
        warnings.append(f"member {fd.worst_member.label} does not settle with the delivered controller in the "
                        "simulate engine (the sweep's batch kernel found every member settled)")
    return dataclasses.replace(result, sweep=sweep, omega_method="family_sweep" if sweep is not None else "fixed",
                               family=fd, warnings=tuple(warnings) + result.warnings,
                               notes=tuple(notes) + result.notes, timings_s={**timings, **result.timings_s})


def _worst_index(runs: list[MemberRun]) -> int:
    """The member with the largest settling; a member that did not settle is worst (the first such)."""
    for i, r in enumerate(runs):
        if r.worst_settling_s is None:
            return i
    return int(np.argmax([r.worst_settling_s for r in runs]))


def _k_note(c: float, tried: list[tuple[float, str]], cert: FamilyResult) -> str:
    steps = ", ".join(f"c = {s:g}: {v}" for s, v in tried)
    return (f"robust design: K_h = {c:g} x the nominal design's K_h, the largest scale tried whose family loop "
            f"certificate (continuous loop, every omega_h, every member) holds ({steps}); margin lower bound "
            f"{cert.margin_lower_bound:.4g}")


def _omega_note(sweep: SweepOutcome | None, members: int, n_corners: int, fd: FamilyDesign) -> str:
    what = (f"the nominal plant, {n_corners} corners and {fd.draws} members drawn with seed {fd.seed}"
            if fd.kind == "modes" else f"the nominal plant and {members - 1} member files")
    how = (f"omega_h minimizes the worst-case {sweep.metric} over {members} members ({what}) on the nominal "
           f"design's sweep ({sweep.n_runs} points, each simulated for every member; a point where a member does "
           "not settle is rejected)") if sweep is not None else f"omega_h fixed; {members} members simulated ({what})"
    return how + "; the settling figures are sampled (members simulated), the family certificate is rigorous"
