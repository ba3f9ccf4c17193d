"""``design``: gatekeeping (certify first), K_h from the LMI, omega_h from a sweep.

Functional core: no printing, no files. The shell renders :class:`DesignResult`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Callable

import numpy as np

from higs_cli.controller import Controller
from higs_cli.errors import ArgumentError, InputError, NegativeResult
from higs_cli.lti import dc_gain
from higs_cli.plant import Implementation, Plant
from higs_cli.synthesis.lmi import LmiResult, solve_gains
from higs_cli.synthesis.loop_guarantee import LOOP_GUARANTEES
from higs_cli.synthesis.options import DesignOptions
from higs_cli.synthesis.resonance import default_grid, first_resonance
from higs_cli.synthesis.result import Delivered, DesignResult, SweepOutcome
from higs_cli.synthesis.small_gain import higs_gain_bound, small_gain_bands
from higs_cli.synthesis.sweep import Progress, run_sweep
from higs_cli.verdicts import NI_VERDICTS, NO_NI_PLANT, Guarantee, Verdict

# Without a sample rate in the plant file the sweep still needs one (a stand-in for continuous
# time, reported as such): this many samples per period of the fastest pole, and at least
# SAMPLES_PER_RESONANCE per period of the first resonance, where the HIGS does its work (sampled
# DF error ~ 2.3 / samples per period, docs/theory.md §6). The plant itself is discretized exactly (ZOH).
SAMPLES_PER_FASTEST_PERIOD = 20
SAMPLES_PER_RESONANCE = 200
MAX_STEPS_PER_RUN = 200_000   # for n <= 8 states (cost per step ~ n^2); the resonance rule has priority


def controller_type(plant: Plant, requested: str | None) -> str:
    p, m = plant.shape
    if p != m:
        raise InputError(plant.source_file, "shape", f"a HIGS design needs a square plant (outputs = inputs), got {p}x{m}")
    if requested is None:
        return "higs" if p == 1 else "multi_higs"
    if requested in ("higs", "cascade_higs") and p != 1:
        raise ArgumentError("ctrl_type", f"{requested} is for SISO plants; this plant is {p}x{m} (use multi_higs)")
    return requested


def _dc_gain_or_refuse(ss, name: str) -> np.ndarray:
    G0 = None
    if abs(np.linalg.det(ss.A)) > 0 and np.linalg.cond(ss.A) < 1e14:
        G0 = dc_gain(ss)
    if G0 is None or not np.all(np.isfinite(G0)):
        raise NegativeResult(f"{name}: the plant has a pole at s = 0 (det A = 0), so G(0) is infinite; the "
                             "design theorem (K_h^-1 - G(0) > 0) needs a minimal NI plant with det A != 0")
    return G0


def lmi_dc_gain(plant: Plant, certify_result: Any) -> np.ndarray:
    """G(0) as the K_h LMI uses it: certify's (the FRD estimate without a model), else the model's (real, 2-D)."""
    G0 = certify_result.dc_gain
    if G0 is None:
        if plant.ss is None:
            raise NegativeResult(f"{plant.name}: no DC gain known (FRD without low-frequency data)")
        G0 = _dc_gain_or_refuse(plant.ss, plant.name)
    return np.atleast_2d(np.real(np.asarray(G0)).astype(float))


NEARBY_WARNING = ("certify: NI only within the printed precision; the NI theorem's guarantee holds for the nearby "
                  "NI plant found inside the precision box")


def gatekeep(verdict: str, force: bool, plant: Plant, summary: str = "") -> tuple[str, list[str]]:
    """Guarantee label and warnings for a certify verdict; refuses ``not_ni`` unless forced."""
    if verdict in NI_VERDICTS:
        return Guarantee.THEOREM, []
    if verdict == Verdict.NI_WITHIN_PRECISION:
        return Guarantee.NEARBY_PLANT, [NEARBY_WARNING + ", not for the model as printed"]
    if verdict in NO_NI_PLANT:
        if not force:
            why = f" ({summary})" if summary else ""
            raise NegativeResult(f"{plant.name}: certify verdict {verdict}{why}; design refused: the HIGS "
                                 "stability theorem needs an NI plant. The force option designs anyway, "
                                 "labeled 'no stability guarantee'")
        return Guarantee.NONE, ["NO STABILITY GUARANTEE: the plant is not certified NI (designed with force)"]
    raise NegativeResult(f"{plant.name}: unknown certify verdict {verdict!r}")


def sweep_implementation(plant: Plant, options: DesignOptions,
                         duration_s: float | None = None) -> tuple[Implementation, list[str]]:
    """The plant's implementation, or (none given) a sample rate chosen from its poles."""
    imp = plant.implementation.merged(options.implementation)
    if imp.sample_rate_hz is not None:
        return imp, []
    assert plant.ss is not None
    fastest = float(np.max(np.abs(np.linalg.eigvals(plant.ss.A)), initial=1.0))
    first = float(np.min(first_resonance(plant.ss)))
    w_fs = SAMPLES_PER_FASTEST_PERIOD * fastest
    if duration_s:
        budget = MAX_STEPS_PER_RUN * min(1.0, (8.0 / plant.ss.n_states) ** 2)
        w_fs = min(w_fs, 2 * math.pi * budget / duration_s)
    fs = float(f"{max(w_fs, SAMPLES_PER_RESONANCE * first) / (2 * math.pi):.3g}")
    note = (f"the plant file sets no implementation.sample_rate_hz: the sweep ran at {fs:g} Hz "
            f"(>= {SAMPLES_PER_FASTEST_PERIOD} samples per period of the fastest pole, >= {SAMPLES_PER_RESONANCE} "
            "per period of the first resonance) as a stand-in for continuous time; set the device's rate "
            "for a design of the real controller")
    return Implementation(sample_rate_hz=fs, delay_samples=imp.delay_samples, output_limit=imp.output_limit), [note]


def resolve_scenario(plant: Plant, options: DesignOptions) -> tuple[Any, list[str]]:
    """The scenario the sweep scores: ``options.scenario``, slowed down (frequency and duration
    scaled together) when ``adapt_scenario`` and the first resonance is below 100 times the pulse
    frequency, so that every half period spans 50 resonance periods and the loop can settle."""
    from dataclasses import replace

    sc = options.scenario
    if not options.adapt_scenario or plant.ss is None:
        return sc, []
    f1 = float(np.min(first_resonance(plant.ss))) / (2 * math.pi)
    f = float(f"{f1 / 100:.2g}")
    if f >= sc.frequency_hz:
        return sc, []
    factor = sc.frequency_hz / f
    new = replace(sc, frequency_hz=f, duration_s=sc.duration_s * factor, start_s=sc.start_s * factor)
    return new, [f"scenario slowed {factor:.3g}x for this plant (first resonance {f1:.3g} Hz): "
                 f"{new.kind} at {f:g} Hz over {new.duration_s:.3g} s; the scenario's frequency_hz/duration_s set it"]


def decay_scenario(plant: Plant, scenario: Any) -> tuple[Any, str] | None:
    """The scenario slowed until each half period lasts twice the open loop's 2 % decay time
    ``ln(50) / min |Re lambda|`` (None when it already does or the plant has no decaying pole)."""
    from dataclasses import replace

    re = -np.linalg.eigvals(plant.ss.A).real
    re = re[re > 0]
    if re.size == 0 or scenario.kind != "pulse":
        return None
    t_decay = math.log(50.0) / float(np.min(re))
    f = float(f"{1.0 / (4.0 * t_decay):.2g}")
    if f >= scenario.frequency_hz:
        return None
    factor = scenario.frequency_hz / f
    new = replace(scenario, frequency_hz=f, duration_s=scenario.duration_s * factor, start_s=scenario.start_s * factor)
    return new, (f"certified synthesis: no certified K_h settled faster than the open loop on the {scenario.frequency_hz:g} "
                 f"Hz pulse; scored on a {f:g} Hz pulse over {new.duration_s:.3g} s instead (each half period twice "
                 f"the open loop's 2 % decay time {t_decay:.3g} s)")


def _sweep_beats_open_loop(sweep: SweepOutcome) -> bool:
    """The sweep's best point settles sooner than the open loop on the sweep's scenario."""
    ch = sweep.chosen_dict()
    if ch is None:
        return False
    ol = sweep.open_loop
    if not all(ol.get("settled", [False])):
        return True
    return float(np.max(ch["settling_time_s"])) < float(np.max(np.asarray(ol["settling_time_s"], float)))


def open_loop_metrics(plant: Plant, scenario, implementation: Implementation) -> dict[str, Any]:
    """Open-loop metrics per output on the sweep's scenario (the discrete engine, same sampling)."""
    from higs_cli.sim.batch import settled_levels
    from higs_cli.sim.discrete import output_limits, simulate_discrete
    from higs_cli.sim.metrics import output_metrics, segment_inputs, segment_starts

    ss = plant.ss
    tr = simulate_discrete(ss, None, scenario, implementation)
    seg = segment_starts(tr.w, scenario)
    lev = settled_levels(dc_gain(ss), None, np.zeros(0), segment_inputs(tr.w, seg),
                         output_limits(implementation, ss.n_inputs))
    ms = output_metrics(tr.t, tr.y, tr.w, scenario, levels=lev, names=plant.output_names())

    def arr(name: str) -> np.ndarray:
        return np.array([np.nan if getattr(m, name) is None else getattr(m, name) for m in ms], float)

    return {"settling_time_s": arr("settling_time_s"), "overshoot_pct": arr("overshoot_pct"),
            "iae": arr("iae"), "settled": [bool(m.settled) for m in ms]}


def _check_design_budget(plant: Plant, ctype: str, options: DesignOptions, scenario: Any,
                         implementation: Any) -> None:
    """Refuse a sweep past its work or measured-memory limit, before any run (:mod:`higs_cli.synthesis.budget`)."""
    from higs_cli.synthesis.budget import check_design_budget

    check_design_budget(plant, ctype, options, scenario, implementation)


def design_controller(plant: Plant, options: DesignOptions, *, certify_result: Any = None,
                      progress: Progress | None = None,
                      simulate_batch: Callable[[np.ndarray, np.ndarray], Any] | None = None,
                      before_sweep: Callable[[], None] | None = None) -> DesignResult:
    """Design a HIGS controller for ``plant`` (the core of :func:`higs_cli.design`).

    Parameters
    ----------
    plant : Plant
        A square plant (model and/or FRD data).
    options : DesignOptions
        What to design and how.
    certify_result : CertifyResult, optional
        Reuse a certify run; by default :func:`higs_cli.ni.certify` runs first.
    progress : callable(done, total, label), optional
        Called as the sweep advances.
    simulate_batch : callable(k_h (N, c), omega_h (N, c)) -> SweepResult-like, optional
        Replaces :func:`higs_cli.sim.batch.sweep` (tests only).
    before_sweep : callable(), optional
        Called once right before the first sweep run; it does not change any result.

    Returns
    -------
    DesignResult
        The delivered controller, its guarantees (strongest first) and every figure of it.

    Raises
    ------
    NegativeResult
        not_ni without ``force`` and without a loop certificate, no certified K_h that settles faster
        than the open loop, an infeasible LMI request, or no acceptable sweep point.
    InputError
        A bad option or a plant the design cannot handle (non-square).
    """
    options.validate()
    timings: dict[str, float] = {}
    ctype = controller_type(plant, options.ctrl_type)
    # a request past the sweep's budget is bad input: refused before certify and the LMI spend seconds
    implementation = plant.implementation.merged(options.implementation)
    rate_source = ("options" if options.implementation is not None and options.implementation.sample_rate_hz
                   else "plant") if implementation.sample_rate_hz is not None else "none"
    scenario, scenario_notes = None, []
    if plant.ss is not None:
        scenario, more = resolve_scenario(plant, options)
        implementation, extra = sweep_implementation(plant, options, scenario.duration_s)
        if extra:
            rate_source = "stand-in"
        scenario_notes = more + extra
        _check_design_budget(plant, ctype, options, scenario, implementation)
    # the delivered controller always states its delay (0 when none is set): the file and the API agree
    implementation = dataclasses.replace(implementation, delay_samples=implementation.delay)
    t0 = time.perf_counter()
    if certify_result is None:
        from higs_cli.ni import certify

        certify_result = certify(plant)
    timings["certify"] = time.perf_counter() - t0
    verdict = certify_result.verdict
    summary = getattr(certify_result, "summary", "")
    # not NI: the loop certificate (higs_cli.synthesis.loop_guarantee) is the only guarantee: certified synthesis
    certified_synthesis = verdict in NO_NI_PLANT and plant.ss is not None and not options.force
    if certified_synthesis:
        from higs_cli.synthesis.loop_guarantee import precheck

        precheck(plant, verdict, summary)
    guarantee, warnings = gatekeep(verdict, options.force or certified_synthesis, plant, summary)
    if plant.ss is None and guarantee == Guarantee.THEOREM:  # data alone: NI on the measured band only
        guarantee = Guarantee.DATA_ONLY
        warnings.append("FRD-only plant: no stability theorem applies to measured data alone; the design below "
                        "is a describing-function argument on the data (higs fit gives a model with a guarantee)")
    notes: list[str] = []
    G0 = lmi_dc_gain(plant, certify_result)
    if plant.ss is None:
        notes.append("G(0) from certify's FRD estimate (lowest measured frequency): the LMI is only as good as "
                     "the data's low-frequency end")
    nearby = getattr(certify_result, "nearby", None)
    nearby_G0 = _dc_gain_or_refuse(nearby, f"{plant.name} (nearby NI plant)") \
        if (guarantee == Guarantee.NEARBY_PLANT and nearby is not None) else None
    if nearby_G0 is not None:
        notes.append("K_h meets the LMI for both the printed G(0) and the nearby NI plant's G(0)")
    elif guarantee == Guarantee.NEARBY_PLANT:
        warnings.append("certify returned no nearby plant: K_h meets the LMI for the printed G(0) only")

    t0 = time.perf_counter()
    objective = options.objective or "max-min"
    fraction = options.gain_fraction if options.gain_fraction is not None else 1.0
    lmi = solve_gains(G0, ctrl_type=ctype, objective=objective, margin=options.margin,
                      max_dc_gain_increase=options.max_dc_gain_increase,
                      gain_fraction=fraction if options.gains_fixed else 1.0,
                      min_gain=options.min_gain, nearby_G0=nearby_G0, source=plant.source_file or plant.name)
    timings["lmi"] = time.perf_counter() - t0
    warnings += list(lmi.warnings)

    from higs_cli.synthesis.loop_guarantee import certificate_engine, certified_cap, check_delivered

    # the certificate is for the device's loop: the sampled one at the plant's real rate, else the continuous one
    cert_engine = certificate_engine(plant, options.implementation)
    cap = 1.0           # K_h search bound, as a multiple of the LMI's K_h (certified synthesis: <= 1)
    if certified_synthesis:
        t0 = time.perf_counter()
        cap, _cert = certified_cap(plant, ctype, lmi.k_h, verdict, cert_engine, options.implementation)
        timings["certified_range"] = time.perf_counter() - t0
        if options.gains_fixed and cap < 1.0:
            raise NegativeResult(f"{plant.name}: certify verdict {verdict}; the requested gains "
                                 f"({', '.join(f'{k:.4g}' for k in lmi.k_h)}) are outside the loop certificate's "
                                 f"certified range ({cap:.4g} x them, {cert_engine} engine): design refused")
        if cap < 1.0:
            lmi = lmi.with_fraction(G0, lmi.gain_fraction * cap)
            notes.append(f"certified synthesis: the loop certificate ({cert_engine} engine) certifies the LMI's K_h "
                         f"direction up to {cap:.4g} x its optimum; the K_h search (gain fractions x "
                         f"{cap:.4g}) and the omega_h sweep run inside that certified set")
        else:
            notes.append(f"certified synthesis: the loop certificate ({cert_engine} engine) certifies the LMI's "
                         "optimal K_h; the K_h search and the omega_h sweep run up to it")

    t0 = time.perf_counter()
    sweep: SweepOutcome | None = None
    frd_tuning = None
    notes += scenario_notes
    if options.omega_h is not None:
        omega = tuple(float(v) for v in options.omega_h)
        want = 2 if ctype == "cascade_higs" else G0.shape[0]
        if len(omega) != want:
            raise ArgumentError("omega_h", f"expected {want} values, got {len(omega)}")
        method = "fixed"
    elif plant.ss is None:
        from higs_cli.freq.loop import tune_omega_frd

        frd_tuning = tune_omega_frd(plant, lmi.k_h, ctype, objective="peak_low_gain")
        omega = tuple(float(v) for v in np.atleast_1d(frd_tuning.omega_h))
        method = "frd_describing_function"
        notes.append("FRD-only plant: omega_h was chosen in the frequency domain from the describing-function "
                     "closed loop (a quasi-linear argument, not a time-domain simulation or a guarantee): "
                     f"{frd_tuning.rule}; peak reduction on the data {frd_tuning.peak_reduction_db:.1f} dB")
        warnings += list(frd_tuning.warnings)
    else:
        if np.any(plant.ss.D != 0):
            # not bad input: the plant may well be NI; the sampled HIGS loop with a feedthrough is an
            # algebraic loop the sweep's engine does not close, so omega_h cannot be tuned here
            raise NegativeResult(f"{plant.name}: D != 0 (feedthrough): the time-domain omega_h sweep needs a "
                                 "strictly proper plant (D = 0); give omega_h explicitly or remove D. K_h from the "
                                 f"LMI would be {', '.join(f'{k:.4g}' for k in np.atleast_1d(lmi.k_h))}")
        sweep = time_domain_sweep(plant, ctype, lmi, G0, options, scenario, implementation, progress,
                                   simulate_batch, before_sweep)
        if certified_synthesis and options.adapt_scenario and not _sweep_beats_open_loop(sweep):
            # inside the certified set the HIGS may add little damping: on a pulse whose half period is
            # shorter than the plant's own decay nothing settles, so score on one that lets the loop settle
            longer = decay_scenario(plant, scenario)
            if longer is not None:
                scenario, note = longer
                implementation, extra = sweep_implementation(plant, options, scenario.duration_s)
                implementation = dataclasses.replace(implementation, delay_samples=implementation.delay)
                _check_design_budget(plant, ctype, options, scenario, implementation)
                notes.append(note)
                sweep = time_domain_sweep(plant, ctype, lmi, G0, options, scenario, implementation, progress,
                                           simulate_batch, None)
        if sweep.chosen is None:
            counts = ", ".join(f"{n} {r}" for r, n in sweep.rejected_counts().items())
            where = " inside the certified gain range" if certified_synthesis else ""
            raise NegativeResult(f"{plant.name}: no omega_h on the grid is acceptable{where} ({sweep.n_runs} runs: "
                                 f"{counts}); widen the grid, relax max_overshoot or lengthen the scenario")
        i = sweep.chosen
        from higs_cli.synthesis.sweep import robustness_warning

        ridge = robustness_warning(float(sweep.scores[i]), sweep.robustness, sweep.metric)
        if ridge:
            warnings.append(ridge)
        omega = tuple(float(v) for v in sweep.omega_h[i])
        if not options.gains_fixed:  # the sweep's fractions are of the search bound lmi.gain_fraction
            lmi = lmi.with_fraction(G0, float(sweep.fraction[i]) * lmi.gain_fraction)
        method = "time_domain_sweep"
    timings["omega"] = time.perf_counter() - t0
    if ctype == "cascade_higs" and lmi.k_h[1] * omega[0] > lmi.k_h[0] * omega[1] * (1 + 1e-12):
        raise ArgumentError("omega_h", "cascade NNI condition k2*omega1 <= k1*omega2 violated")
    extra: dict[str, Any] = {"certify_verdict": verdict, "guarantee": guarantee, "sample_rate_source": rate_source}
    ctrl = Controller(type=ctype, k_h=tuple(lmi.k_h), omega_h=omega, implementation=implementation,
                      name=f"{plant.name}_higs_design", extra=extra)
    t0 = time.perf_counter()
    loop_check = None
    if plant.ss is not None:
        loop_check = check_delivered(plant, ctrl, cert_engine, options.implementation,
                                     gain_scale=cap if certified_synthesis else None)
    timings["loop_certificate"] = time.perf_counter() - t0
    if certified_synthesis and (loop_check is None or not loop_check.certified):
        raise NegativeResult(f"{plant.name}: certify verdict {verdict}; the chosen gains "
                             f"({', '.join(f'{k:.4g}' for k in lmi.k_h)}) inside the certified range did not "
                             f"certify again ({loop_check.reason if loop_check else 'not applicable'}): design refused")
    if loop_check is not None and loop_check.certified:
        if guarantee == Guarantee.NONE or certified_synthesis:
            warnings = [w for w in warnings if not w.startswith("NO STABILITY")]
            guarantee = loop_check.key
        else:  # an NI-based guarantee keeps its key; the loop certificate is listed with it (guarantees)
            ctrl = dataclasses.replace(ctrl, extra={**ctrl.extra, "loop_guarantee": LOOP_GUARANTEES[loop_check.key]})
            if guarantee == Guarantee.NEARBY_PLANT:  # the model as printed is covered after all: not a warning
                warnings = [w for w in warnings if not w.startswith(NEARBY_WARNING)]
                notes.append(NEARBY_WARNING + "; the loop certificate covers the model as printed")
        notes.append(f"loop certificate ({loop_check.engine} engine): the delivered K_h is certified for "
                     f"{loop_check.covers}" + (f"; {loop_check.reason}" if loop_check.fixed_omega_h else ""))
        notes += list(loop_check.bands)
    elif loop_check is not None:
        notes.append(f"loop certificate ({loop_check.engine} engine): the delivered K_h is not certified "
                     f"({loop_check.reason})" + (" (forced design: K_h kept)" if options.force else ""))
    ctrl = dataclasses.replace(ctrl, extra={**ctrl.extra, "guarantee": guarantee})
    # mixed NI/small-gain heuristic where certify found the plant not NI (docs/theory.md §3)
    small_gain = small_gain_bands(plant, getattr(certify_result, "violation_bands", ()) or (),
                                  higs_gain_bound(ctype, lmi.k_h))
    if math.isfinite(options.max_dc_gain_increase):
        notes.append(f"DC gain from an input disturbance rises by up to {lmi.dc_gain_increase:.3g}x in gain mode "
                     f"(bound max_dc_gain_increase = {options.max_dc_gain_increase:g}x)")
    else:
        notes.append(f"DC gain from an input disturbance rises by up to {lmi.dc_gain_increase:.3g}x in gain mode (unbounded request)")
    t0 = time.perf_counter()
    delivered = deliver(plant, ctrl, scenario, lmi, options, sweep, rate_source)
    timings["delivered_run"] = time.perf_counter() - t0
    if certified_synthesis and not _beats_open_loop(delivered):
        raise NegativeResult(f"{plant.name}: certify verdict {verdict}; no K_h inside the loop certificate's "
                             f"certified range settles faster than the open loop (best: worst-output settling "
                             f"{_seconds(delivered.worst_settling_s)} against "
                             f"{_seconds(delivered.open_loop_worst_settling_s)} open loop on the {scenario.kind} "
                             "scenario): nothing delivered; a controller that does not damp is no design")
    if rate_source == "stand-in":
        warnings.append(f"stand-in sample rate: implementation.sample_rate_hz = {implementation.sample_rate_hz:g} Hz "
                        "is not the device's (the plant file sets none); it is marked design.sample_rate_source: "
                        "stand-in in the controller file, and higs codegen refuses it without --sample-rate-hz")
    return DesignResult(plant=plant.name, controller=ctrl, lmi=lmi, sweep=sweep, certify_verdict=verdict,
                        guarantee=guarantee, dc_gain_increase=lmi.dc_gain_increase, omega_method=method,
                        scenario=scenario,
                        warnings=tuple(warnings), notes=tuple(notes), frd_tuning=frd_tuning, timings_s=timings,
                        small_gain=small_gain, loop_check=loop_check, delivered=delivered)


def _seconds(v: float | None) -> str:
    if v is None:
        return "not settled"
    return f"{v * 1e3:.4g} ms" if v < 1.0 else f"{v:.4g} s"


def _beats_open_loop(d: Delivered) -> bool:
    """The delivered loop settles (every output) and sooner than the open loop (which may not settle)."""
    if d.worst_settling_s is None:
        return False
    return d.open_loop_worst_settling_s is None or d.worst_settling_s < d.open_loop_worst_settling_s


def _rows(metrics: list, ratio: list | None) -> tuple[dict[str, Any], ...]:
    out = []
    for i, m in enumerate(metrics):
        out.append({"output": m.output, "peak": m.peak, "settling_time_s": m.settling_time_s,
                    "overshoot_pct": m.overshoot_pct, "iae": m.iae, "final_value": m.final_value,
                    "settled": bool(m.settled),
                    "dc_gain_ratio": None if ratio is None else float(ratio[i])})
    return tuple(out)


def _worst(rows: tuple[dict[str, Any], ...]) -> float | None:
    vals = [r["settling_time_s"] for r in rows]
    return None if any(v is None or not r["settled"] for v, r in zip(vals, rows)) else float(max(vals))


def deliver(plant: Plant, ctrl: Controller, scenario: Any, lmi: LmiResult, options: DesignOptions,
            sweep: SweepOutcome | None, rate_source: str) -> Delivered:
    """Every figure of the delivered controller from one run of it (see :class:`Delivered`).

    A model: :func:`higs_cli.sim.simulate` on ``scenario`` with the controller's implementation
    (the sampled engine, what ``higs simulate`` runs). FRD only: the describing-function closed loop.
    """
    imp = plant.implementation.merged(ctrl.implementation)
    fs = imp.sample_rate_hz
    if plant.ss is None:
        from higs_cli.freq.loop import frequency_response

        engine = "discrete" if fs else "continuous"
        fr = frequency_response(plant, ctrl, sampled=engine == "discrete")
        rows = tuple({"source": r.source, "output": p.channel, "open_loop_peak_db": p.open_loop_peak_db,
                      "closed_loop_peak_db": p.closed_loop_peak_db, "reduction_db": p.reduction_db,
                      "closed_loop_peak_hz": p.closed_loop_peak_hz}
                     for r in fr.responses for p in r.peaks)
        return Delivered(kind="frequency_domain", engine=engine, sample_rate_hz=fs, sample_rate_source=rate_source,
                         delay_samples=imp.delay, outputs=rows, lmi_margin=lmi.margin,
                         dc_gain_increase=lmi.dc_gain_increase, run=fr)
    from higs_cli.sim import simulate
    from higs_cli.synthesis.sweep import score_runs

    run = simulate(plant, ctrl, scenario)
    dc = run.dc_gain_change
    closed = _rows(run.metrics["closed_loop"], None if dc is None else list(dc["diagonal_ratio"]))
    opened = _rows(run.metrics["open_loop"], [1.0] * len(run.metrics["open_loop"]))
    score = None
    if sweep is not None:
        def arr(rows, key):
            return np.array([[np.inf if r[key] is None else r[key] for r in rows]], float)

        agg = {"settling": np.max(arr(closed, "settling_time_s"), axis=1),
               "overshoot": np.max(arr(closed, "overshoot_pct"), axis=1), "iae": np.sum(arr(closed, "iae"), axis=1),
               "diverged": np.array([False]), "settled": np.array([all(r["settled"] for r in closed)])}
        ol = {"settling": float(np.max(np.asarray(sweep.open_loop["settling_time_s"], float))),
              "overshoot": float(np.max(np.asarray(sweep.open_loop["overshoot_pct"], float))),
              "iae": float(np.sum(np.asarray(sweep.open_loop["iae"], float)))}
        sc, _ = score_runs(agg, sweep.metric, sweep.weights, ol, None)
        score = float(sc[0]) if np.isfinite(sc[0]) else None
    return Delivered(kind="time_domain", engine="discrete", sample_rate_hz=fs, sample_rate_source=rate_source,
                     delay_samples=imp.delay, scenario=scenario, outputs=closed, open_loop=opened,
                     worst_settling_s=_worst(closed), open_loop_worst_settling_s=_worst(opened), score=score,
                     lmi_margin=lmi.margin, dc_gain_increase=lmi.dc_gain_increase, run=run)


def time_domain_sweep(plant: Plant, ctype: str, lmi: LmiResult, G0: np.ndarray, options: DesignOptions,
                       scenario: Any, implementation: Implementation, progress: Progress | None,
                       simulate_batch: Callable | None, before_sweep: Callable[[], None] | None = None
                       ) -> SweepOutcome:
    """The omega_h sweep of a design (grid around k_h times each first resonance, refinement, robustness).

    ``simulate_batch`` replaces the batch kernel on ``plant`` (tests; the robust design passes the
    worst case over a family's members, :mod:`higs_cli.synthesis.family_design`). With
    ``options.gains_fixed`` only omega_h is swept, at ``lmi.k_h``.
    """
    ss = plant.ss
    assert ss is not None
    ref = first_resonance(ss)
    c = 2 if ctype == "cascade_higs" else ref.size
    if ctype == "cascade_higs":
        ref = np.array([ref[0], ref[0]])
    if options.grid is not None:
        g = [np.asarray(v, float) for v in options.grid]
        if len(g) == 1:
            g = g * c
        if len(g) != c:
            raise ArgumentError("grid", f"expected one grid for all channels or {c}, got {len(g)}")
        grid = g
    else:
        # omega_h enters the HIGS only through omega_h / (k_h omega) (switching angle
        # gamma = 2 atan(k_h omega / omega_h)), so the grid centres on k_h * first resonance
        grid = default_grid(np.asarray(lmi.k_h, float) * ref, options.grid_points, options.grid_span)
    if options.gains_fixed:
        fractions: tuple[float, ...] = (1.0,)
        fixed = np.asarray(lmi.k_h, float)

        def gains_for(f: float) -> np.ndarray:
            return fixed
    else:
        fractions = tuple(options.gain_fractions)
        cache: dict[float, np.ndarray] = {}
        base = lmi.gain_fraction   # the K_h search bound (certified synthesis: the certified range), 1 otherwise

        def gains_for(f: float) -> np.ndarray:
            if f not in cache:
                cache[f] = np.asarray(lmi.with_fraction(G0, f * base).k_h, float)
            return cache[f]
    if simulate_batch is None:
        from higs_cli.sim.batch import sweep as batch_sweep

        def simulate_batch(K: np.ndarray, W: np.ndarray) -> Any:
            return batch_sweep(ss, ctype, K, W, scenario, implementation)
    ol = open_loop_metrics(plant, scenario, implementation)
    context = {"scenario": scenario.to_dict(), "first_resonance_rad_s": list(ref),
               "grid_center_rad_s": list(np.asarray(lmi.k_h, float) * ref),
               "implementation": {"sample_rate_hz": implementation.sample_rate_hz,
                                  "delay_samples": implementation.delay}}
    if before_sweep is not None:
        before_sweep()
    return run_sweep(ctrl_type=ctype, gains_for=gains_for, grid=grid, fractions=fractions, metric=options.metric,
                     weights=options.weights, max_overshoot=options.max_overshoot,
                     refine_rounds=options.refine_rounds, simulate_batch=simulate_batch, open_loop=ol,
                     progress=progress, context=context)
