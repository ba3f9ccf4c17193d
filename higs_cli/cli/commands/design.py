"""`higs design`: K_h from the LMI, omega_h from a simulated sweep, with gatekeeping by certify."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from higs_cli.cli.commands.common import emit_json, one_line_errors, output_mode, stderr_console, stdout_console
from higs_cli.cli.markup import markup_text as esc  # names and texts from files: rich markup and control characters
from higs_cli.verdicts import GuaranteeKind, GuaranteeModel

HELP = """Design a HIGS controller for the plant in PLANT (a plant file or a bundled name).

Runs certify first, then states every guarantee that holds for the delivered controller, strongest
first (docs/design.md): the loop certificate for the model as given, the NI theorem (for the model,
or for the nearby NI plant when certify says ni_within_precision), data only. not_ni / undecided
with a model: certified synthesis: the loop certificate's certified gain range bounds the K_h search
before omega_h is tuned, the delivered pair is certified again, and it must settle faster than the
open loop, else nothing is delivered; refused when no certificate exists, unless --force ("no
stability guarantee"). FRD-only plants: omega_h from the describing-function closed loop on the
data, no stability claim (--fit designs on a fitted NI model instead).

--family (a plant file with a family: block, docs/families.md): robust design. K_h is the nominal
design's, scaled by c in (0, 1] (c = 1, else bisection) until the family loop certificate holds
(continuous loop, every omega_h, every member: rigorous); omega_h minimizes the worst-case settling
over the members simulated (the nominal plant, the corners, 16 members drawn with seed 0: sampled).
The report adds the spread of settling times, the worst member's response next to the nominal one,
and worst_member.yaml (that member as a plant file, for `higs simulate`).

K_h: largest diagonal gains with K_h^-1 - sym G(0) >= MARGIN I and a DC-gain increase
1/(1 - lambda_max(K^1/2 G0 K^1/2)) <= X (convex SDP, Clarabel, checked independently after the
solve). Without --objective/--gain-fraction the gains are equal (max-min direction) and their
scaling is swept jointly with omega_h. omega_h: simulated sweep (the plant's sample rate and
delay, the batch kernel) on a log grid around k_h times each channel's first resonance, refined
around the best point; a warning flags a narrow optimum (+-5 % omega_h or +-10 % k_h). Every
figure shown or written is from one run of the delivered controller, which `higs simulate PLANT
--controller CTRL` repeats. Without a sample rate in the plant file the rate written is a stand-in,
marked so (design.sample_rate_source: stand-in). Progress goes to stderr; -q prints the result line only.

Exit codes: 0 design written (also for ni_within_precision, a loop-certified design and --force,
with the label); 1 refused (not_ni/undecided without a loop certificate and without --force, or no
certified K_h that damps), infeasible LMI request, G(0) not PSD, or no acceptable sweep point;
2 bad input or usage."""


def _floats(text: str, opt: str) -> tuple[float, ...]:
    from higs_cli.errors import InputError

    try:
        vals = tuple(float(v) for v in text.replace(" ", "").split(",") if v != "")
    except ValueError:
        raise InputError("command line", opt, f"expected comma-separated numbers, got {text!r}") from None
    if not vals:
        raise InputError("command line", opt, "expected at least one number")
    return vals


def parse_grid(text: str) -> tuple[tuple[float, ...], ...]:
    """``LO:HI:N`` (log-spaced, rad/s) or ``v1,v2,...``; channels separated by ``;``."""
    import numpy as np

    from higs_cli.errors import InputError

    out = []
    for part in text.split(";"):
        part = part.strip()
        if ":" in part:
            bits = part.split(":")
            try:
                lo, hi, n = float(bits[0]), float(bits[1]), int(bits[2])
                if len(bits) != 3 or not (0 < lo < hi) or not 2 <= n <= 200:
                    raise ValueError
            except (ValueError, IndexError):
                raise InputError("command line", "--grid", f"expected LO:HI:N with 0 < LO < HI, 2 <= N <= 200, got {part!r}") from None
            out.append(tuple(float(v) for v in np.geomspace(lo, hi, n)))
        else:
            out.append(_floats(part, "--grid"))
    return tuple(out)


def register(app: typer.Typer) -> None:
    @app.command("design", help=HELP)
    @one_line_errors
    def design_cmd(
        plant_file: Path = typer.Argument(..., metavar="PLANT", help="Plant file (YAML).", show_default=False),
        out: Optional[Path] = typer.Option(None, "-o", "--output", metavar="CTRL",
                                           help="Write the controller file (loadable by `higs simulate`)."),
        json_path: Optional[Path] = typer.Option(None, "--json", metavar="PATH",
                                                 help="Write the full design result as JSON ('-': stdout)."),
        report: Optional[Path] = typer.Option(None, "--report", metavar="DIR",
                                              help="Write report.md, report.html, sweep.png, response.png, design.json to DIR."),
        compare: Optional[Path] = typer.Option(None, "--compare", metavar="CTRL", help="Reference controller file to compare against "
                                               "[default with --report: configs/<plant name>_*.yaml next to the plant folder, if any]."),
        no_compare: bool = typer.Option(False, "--no-compare", help="No reference design in the report."),
        ctrl_type: Optional[str] = typer.Option(None, "--type", metavar="TYPE", help="higs | multi_higs | cascade_higs [default: higs for SISO, multi_higs for MIMO]."),
        objective: Optional[str] = typer.Option(None, "--objective", metavar="OBJ", help="max-min | max-trace | logdet: fixes K_h (no gain sweep)."),
        gain_fraction: Optional[float] = typer.Option(None, "--gain-fraction", metavar="F", help="Use this fraction (0, 1] of the largest feasible gains (fixes K_h)."),
        margin: float = typer.Option(0.0, "--margin", metavar="MARGIN", help="Require K_h^-1 - sym G(0) >= MARGIN I."),
        max_dc: float = typer.Option(3.0, "--max-dc-gain-increase", metavar="X", help="Bound X > 1 on the DC-gain increase (inf: none)."),
        min_gain: Optional[float] = typer.Option(None, "--min-gain", metavar="K", help="Lower bound on every loop gain (can make a margin infeasible)."),
        grid: Optional[str] = typer.Option(None, "--grid", metavar="GRID", help="omega_h grid, rad/s: LO:HI:N (log) or v1,v2,...; ';' between channels."),
        grid_points: int = typer.Option(13, "--grid-points", metavar="N", help="Points per channel of the default grid."),
        grid_span: str = typer.Option("0.05,2", "--grid-span", metavar="LOW,HIGH", help="Default grid from LOW to HIGH times k_h x each channel's first resonance."),
        omega_h: Optional[str] = typer.Option(None, "--omega-h", metavar="W1,W2,...", help="Fix omega_h (comma list, rad/s): no sweep."),
        scenario: str = typer.Option("pulse", "--scenario", metavar="KIND", help="pulse (input-disturbance pulse train, the paper's experiment) or step."),
        duration: Optional[float] = typer.Option(None, "--duration", metavar="SECONDS", help="Scenario length, s [default: two pulse periods; step 0.2 s]."),
        pulse_hz: Optional[float] = typer.Option(None, "--pulse-hz", metavar="HZ", help="Pulse frequency, Hz [default: 10, slower for plants below 1 kHz]."),
        amplitude: float = typer.Option(0.1, "--amplitude", metavar="A", help="Pulse/step amplitude (plant input units)."),
        metric: str = typer.Option("settling", "--metric", metavar="METRIC",
                                   help="settling | overshoot | iae | mix (worst output; mix: weights on open-loop-normalized values)."),
        weights: str = typer.Option("1,1,1", "--weights", metavar="WS,WO,WI", help="mix weights: settling,overshoot,iae."),
        max_overshoot: Optional[float] = typer.Option(None, "--max-overshoot", metavar="PCT", help="Reject points whose overshoot exceeds this (%)."),
        refine: int = typer.Option(3, "--refine", metavar="N", help="Refinement rounds around the best point."),
        force: bool = typer.Option(False, "--force", help="Design even if certify says not_ni (labeled: no stability guarantee)."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="Print only the result line (no progress, tables, notes)."),
        fit: bool = typer.Option(False, "--fit", help="Fit an NI model to the plant's FRD data (as higs fit) and design "
                                 "on it: the guarantee is for the model; the loop on the data is reported next to it."),
        family: bool = typer.Option(False, "--family", help="Robust design for the plant file's family: block: the family "
                                    "loop certificate holds, the worst-case settling over the members simulated is smallest."),
    ) -> None:
        import math

        from higs_cli.errors import InputError
        from higs_cli.io.files import load_controller, load_plant
        from higs_cli.sim.scenarios import Scenario
        from higs_cli.synthesis import DesignOptions

        output_mode(json_path, False)
        from higs_cli.io.safe_paths import check_outputs

        check_outputs([(out, "the controller file"), (json_path, "the JSON file"), (report, "the report folder")],
                      [plant_file, compare])
        plant = load_plant(plant_file)
        ref = load_controller(compare) if compare is not None else None
        ref_note = ""
        if ref is None and report is not None and not no_compare:
            compare, ref = _find_reference(plant_file, plant)
            if ref is not None:
                ref_note = f"reference design {compare} found next to the plant folder (--no-compare skips it)"
        span = _floats(grid_span, "--grid-span")
        if len(span) != 2:
            raise InputError("command line", "--grid-span", "expected LOW,HIGH")
        w = _floats(weights, "--weights")
        opts = DesignOptions(
            ctrl_type=ctrl_type, objective=objective, gain_fraction=gain_fraction, margin=margin,
            max_dc_gain_increase=max_dc, min_gain=min_gain,
            grid=parse_grid(grid) if grid else None, grid_points=grid_points, grid_span=(span[0], span[1]),
            omega_h=_floats(omega_h, "--omega-h") if omega_h else None,
            scenario=Scenario(kind=scenario, amplitude=amplitude, frequency_hz=10.0 if pulse_hz is None else pulse_hz,
                              duration_s=duration if duration is not None else
                              (2.0 / (pulse_hz or 10.0) if scenario == "pulse" else 0.2)),
            adapt_scenario=duration is None and pulse_hz is None,
            metric=metric, weights=w if len(w) == 3 else (math.nan,) * 3, max_overshoot=max_overshoot,
            refine_rounds=refine, force=force).validate()
        err = stderr_console()
        fit_design = None
        progress = _progress(err, quiet)
        if fit and family:
            raise InputError("command line", "--family", "robust design does not combine with --fit (a family needs "
                             "a state-space model of the nominal plant)")
        if fit:
            from dataclasses import replace as _replace

            from higs_cli.fit.design_fit import design_on_fit

            fit_design = design_on_fit(plant, opts, progress=progress)
            result = fit_design.design
            plant = _replace(plant, ss=fit_design.fit.plant.ss)  # simulate, compare and report on the model
        else:
            from higs_cli.api import design

            if progress is not None:
                progress(0, 0, "certify + K_h LMI")
            # robust design: the family of the plant file (its nominal is the plant loaded above)
            result = design(plant_file, opts, family=True, progress=progress) if family else \
                design(plant, opts, progress=progress)
        if progress is not None:
            progress(0, 0, "")  # the end: a live bar closes
        comparison = None
        if plant.ss is None and ref is not None:
            err.print("[yellow]warning:[/] --compare needs a state-space model to simulate; skipped for this FRD-only plant")
        d = result.delivered
        if d is not None and d.kind == "time_domain":
            from higs_cli.synthesis.compare import compare_designs

            comparison = compare_designs(plant, result.controller, d.scenario, ref if plant.ss is not None else None,
                                         reference_name=(ref.name or compare.stem) if ref is not None else "",
                                         designed=d.run)
        from higs_cli.io.atomic import write_text
        from higs_cli.synthesis import controller_yaml

        if out is not None:
            from higs_cli import __version__

            write_text(out, controller_yaml(result, tool_version=__version__))
        if json_path is not None:
            data = result.to_dict()
            if fit_design is not None:
                data.update(fit_design.to_dict())
            if comparison is not None:
                data["comparison"] = comparison.to_dict()
            emit_json(json_path, data)
        if report is not None:
            from higs_cli.io.safe_paths import report_folder
            from higs_cli.report.design_report import write_report

            with report_folder(report) as folder:  # a failure leaves no half-written folder
                write_report(folder, plant, result, opts, comparison)
        if quiet:
            stdout_console().print(esc(result_line(result, out)), highlight=False, soft_wrap=True)
            return
        if ref_note:
            err.print(f"note: {esc(ref_note)}")
        for msg in result.warnings:
            err.print(f"[yellow]warning:[/] {esc(msg)}")
        err.file.flush()
        _summary(result, comparison, out, report)
        if fit_design is not None:
            _fit_summary(fit_design)


def _progress(err, quiet: bool):
    """The sweep's progress on stderr: a live bar on a terminal, one line per stage in a pipe or log,
    nothing with -q. Called as progress(done, total, label); label "" closes the bar."""
    if quiet:
        return None
    if not err.is_terminal:
        seen: set[str] = set()

        def lines(done: int, total: int, label: str) -> None:
            if label and label not in seen:
                seen.add(label)
                err.print(f"{label}" + (f": {total} runs" if total else "") + "...", highlight=False)
                err.file.flush()

        return lines
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                   console=err, transient=True)
    tasks: dict[str, int] = {}

    def live(done: int, total: int, label: str) -> None:
        if not label:
            bar.stop()
            return
        if not tasks:
            bar.start()
        if label not in tasks:
            for t in list(tasks.values()):  # a new stage: the previous one is done
                bar.update(t, visible=False)
            tasks[label] = bar.add_task(label if not total else f"sweep: {label}", total=total or None)
        bar.update(tasks[label], completed=done, total=total or None)

    return live


def result_line(result, out) -> str:
    """The one line of ``higs design -q``: the controller, its strongest guarantee, its settling."""
    c = result.controller
    g = result.guarantees[0]
    what = {GuaranteeKind.LOOP_CERTIFICATE: f"loop certificate ({g['engine']})", GuaranteeKind.NI_THEOREM: "NI theorem",
            GuaranteeKind.LOOP_CERTIFICATE_FIXED_OMEGA_H: f"loop certificate at the delivered omega_h ({g['engine']})",
            GuaranteeKind.DATA_ONLY: "data only, no stability guarantee", GuaranteeKind.NONE: "no stability guarantee"}[g["kind"]]
    model = {GuaranteeModel.AS_GIVEN: "for the model as given", GuaranteeModel.NEARBY_NI_PLANT: "for a nearby NI plant",
             GuaranteeModel.FITTED_MODEL: "for the fitted model", GuaranteeModel.MEASURED_DATA: "",
             GuaranteeModel.NONE: ""}[g["model"]]
    d = result.delivered
    perf = ""
    if d is not None and d.kind == "time_domain":
        perf = f"; settling {_settling(d.worst_settling_s)} (open loop {_settling(d.open_loop_worst_settling_s)})"
    elif d is not None and d.outputs:
        perf = f"; DF peak reduction {min(r['reduction_db'] for r in d.outputs):.2f} dB (worst channel)"
    fd = result.family
    if fd is not None:
        perf += (f"; family {fd.certificate.family_verdict}, worst-case settling {_settling(fd.worst_settling_s)} over "
                 f"{len(fd.members)} members")
    rate = " [stand-in sample rate]" if d is not None and d.sample_rate_source == "stand-in" else ""
    return (f"{result.plant}: {c.type} k_h=[{', '.join(f'{k:.6g}' for k in c.k_h)}] "
            f"omega_h=[{', '.join(f'{w:.6g}' for w in c.omega_h)}] rad/s; {what} {model}".rstrip()
            + perf + rate + (f"; wrote {out}" if out is not None else ""))


def _settling(v) -> str:
    if v is None:
        return "not settled"
    return f"{v * 1e3:.4g} ms" if v < 1.0 else f"{v:.4g} s"


def _find_reference(plant_file: Path, plant):
    """A controller file ``configs/<plant name>_*.yaml`` beside the plant's folder, or a bundled one, that fits it."""
    from higs_cli.data import configs_dir
    from higs_cli.errors import InputError
    from higs_cli.io.files import check_controller_fits, load_controller

    cands = []
    for folder in (Path(plant_file).resolve().parent.parent / "configs", configs_dir()):
        import glob as _glob  # the name is data: escaped, and a name with a folder part matches nothing

        safe = "/" not in plant.name and "\0" not in plant.name
        cands += sorted(folder.glob(f"{_glob.escape(plant.name)}_*.yaml")) if folder.is_dir() and safe else []
    for cand in cands:
        try:
            ctrl = load_controller(cand)
            check_controller_fits(plant, ctrl)
        except InputError:
            continue
        return cand, ctrl
    return None, None


def _fmt(v, unit: str = "", scale: float = 1.0, digits: int = 4) -> str:
    import math

    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v * scale:.{digits}g}{unit}"


def _fit_summary(fd) -> None:
    from rich.table import Table

    con = stdout_console()
    t = Table(title="quasi-linear closed loop (describing function): fitted model vs measured data",
              header_style="bold")
    for col in ("source", "channel", "OL peak dB", "CL peak dB", "reduction dB"):
        t.add_column(col, justify="left" if col in ("source", "channel") else "right")
    for r in fd.peak_rows():
        t.add_row(esc(r["source"]), esc(r["channel"]), f"{r['open_loop_peak_db']:.2f}", f"{r['closed_loop_peak_db']:.2f}",
                  f"{r['reduction_db']:.2f}")
    from higs_cli.cli.tables import print_table

    print_table(con, t)
    con.print(f"[dim]note: {esc(fd.loop.note)}[/]")


def _summary(result, comparison, out, report) -> None:
    from rich.table import Table

    from higs_cli.cli.tables import print_table

    con = stdout_console()
    c = result.controller
    con.print(f"[bold]{esc(result.plant)}[/]: {c.type}, certify verdict [bold]{result.certify_verdict}[/]")
    gs = result.guarantees
    style = {GuaranteeKind.LOOP_CERTIFICATE: "green", GuaranteeKind.NI_THEOREM: "green",
             GuaranteeKind.LOOP_CERTIFICATE_FIXED_OMEGA_H: "green", GuaranteeKind.DATA_ONLY: "bold red",
             GuaranteeKind.NONE: "bold red"}
    for n, g in enumerate(gs):
        color = "yellow" if g["model"] in (GuaranteeModel.NEARBY_NI_PLANT, GuaranteeModel.FITTED_MODEL) else style[g["kind"]]
        con.print(f"[{color}]{'' if n == 0 else 'also: '}{esc(g['text'])}[/]")
    t = Table(show_header=True, header_style="bold")
    t.add_column("channel")
    t.add_column("k_h", justify="right")
    t.add_column("omega_h \\[rad/s]", justify="right")
    for i, (k, w) in enumerate(zip(c.k_h, c.omega_h)):
        t.add_row(f"H{i + 1}" if c.type == "cascade_higs" else str(i + 1), f"{k:.6g}", f"{w:.6g}")
    print_table(con, t)
    L = result.lmi
    con.print(f"LMI {L.objective} ({L.solver}: {L.status}); delivered gains: margin lambda_min(K^-1 - G0) = "
              f"{L.margin:.4g}; gain fraction {L.gain_fraction:.3g} of the LMI optimum; DC-gain increase "
              f"{result.dc_gain_increase:.3g}x")
    sw = result.sweep
    d = result.delivered
    if sw is not None and sw.chosen is not None:
        rej = sw.rejected_counts()
        con.print(f"omega_h sweep: {sw.n_runs} runs ({', '.join(f'{n} {r}' for r, n in rej.items()) or 'none rejected'}), "
                  f"metric {sw.metric}")
    if d is not None and d.kind == "time_domain":
        sc = d.scenario
        con.print(f"delivered controller on the {sc.kind} scenario ({sc.frequency_hz:g} Hz, {sc.duration_s:g} s; "
                  f"sampled at {d.sample_rate_hz:g} Hz{' [stand-in rate]' if d.sample_rate_source == 'stand-in' else ''}): "
                  f"worst-output settling {_settling(d.worst_settling_s)}, open loop {_settling(d.open_loop_worst_settling_s)}")
    if result.small_gain:
        from higs_cli.synthesis.small_gain import NOTE, describe

        con.print("small-gain check on certify's violation bands (one line per band):")
        for b in result.small_gain:
            con.print(f"  [{'green' if b.below_one else 'yellow'}]{esc(describe(b))}[/]", highlight=False, soft_wrap=True)
        con.print(f"[dim]note: {NOTE}[/]")
    for n in result.notes:
        con.print(f"[dim]note: {esc(n)}[/]")
    if result.family is not None:
        _family_summary(con, result.family)
    if comparison is not None:
        from higs_cli.numbers import num

        ct = Table(title=f"{comparison.scenario.kind} response (simulate, discrete engine; positive feedback: "
                         "the HIGS loop trades a higher peak and DC gain for faster settling)", header_style="bold")
        for col in ("design", "output", "peak", "settling [ms]", "overshoot [%]", "IAE", "DC gain x open loop"):
            ct.add_column(col.replace("[", "\\["), justify="right" if col not in ("design", "output") else "left",
                          no_wrap=True, overflow="fold")
        for r in comparison.rows():
            st = "not settled" if not r.get("settled", True) else _fmt(r["settling_time_s"], "", 1e3)
            ct.add_row(esc(r["design"]), esc(r["output"]), num(r.get("peak")), st, _fmt(r["overshoot_pct"], "", 1, 3),
                       _fmt(r["iae"]), "-" if r.get("dc_gain_ratio") is None else f"{num(r['dc_gain_ratio'], 4)}x")
        print_table(con, ct)
        if comparison.reference_error:
            con.print(f"[red]reference design: {esc(comparison.reference_error)}[/]")
    elif d is not None and d.kind == "frequency_domain":
        ft = Table(title=f"describing-function closed loop of the delivered controller ({d.engine} HIGS)",
                   header_style="bold")
        for col in ("source", "channel", "OL peak dB", "CL peak dB", "reduction dB"):
            ft.add_column(col, justify="left" if col in ("source", "channel") else "right")
        for r in d.outputs:
            ft.add_row(esc(r["source"]), esc(r["output"]), f"{r['open_loop_peak_db']:.2f}",
                       f"{r['closed_loop_peak_db']:.2f}", f"{r['reduction_db']:.2f}")
        print_table(con, ft)
    if out is not None:
        con.print(f"controller file: {esc(out)}")
    if report is not None:
        con.print(f"report: {esc(report)}/report.html, {esc(report)}/report.md")


def _family_summary(con, fd) -> None:
    """The robust design's lines: the family certificate of the delivered K_h, the settling spread, the worst member."""
    c = fd.certificate
    margin = "" if c.margin_lower_bound is None else f", margin lower bound {c.margin_lower_bound:.4g}"
    con.print(f"family {esc(fd.family)}: loop certificate of the delivered K_h (continuous, every omega_h) "
              f"[bold]{c.family_verdict}[/]{margin}; K_h = {fd.gain_scale:g} x the nominal design's")
    sp = fd.spread
    stats = "" if "max_s" not in sp else (f"min {_settling(sp['min_s'])}, median {_settling(sp['median_s'])}, "
                                          f"max {_settling(sp['max_s'])}")
    con.print(f"settling over {sp['members']} members simulated: {stats}"
              + (f" ({sp['not_settled']} not settled)" if sp["not_settled"] else ""))
    w = fd.worst_member
    con.print(f"worst member: {esc(w.label)}" + (f" (scales {esc(str(w.params))})" if w.params is not None else "")
              + f", settling {_settling(w.worst_settling_s)}")
