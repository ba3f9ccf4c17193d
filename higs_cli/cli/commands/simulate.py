"""`higs simulate`: open vs closed loop on a scenario, metrics, invariants, files."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Optional

import typer

from higs_cli.cli.commands.common import (
    LENIENT_CONTEXT,
    emit_json,
    fail,
    one_line_errors,
    output_mode,
    print_table,
    reject_extra_args,
    stderr_console,
    stdout_console,
)
from higs_cli.cli.markup import markup_text as esc  # names and texts from files: rich markup and control characters

HELP = """Simulate PLANT open loop and with the HIGS controller of --controller on one scenario.

The default engine is the sampled controller as the device runs it (exact ZOH plant at the
implementation's sample rate, integrate-then-project HIGS, computation delay, output limit);
--engine continuous runs the exact event-driven hybrid loop. Sign conventions: positive feedback
e = y, u = HIGS(e) + w(t); the scenario signal w enters at the plant input (pulse: input
disturbance pulse train, the paper's experiment; step: command step at the plant input).

Scenarios: pulse (--amplitude, --pulse-hz, --duty), step (--amplitude, --start), sine
(--amplitude, --pulse-hz), chirp (--amplitude, --pulse-hz start, --f1-hz end), file
(--input-file CSV with header t,w1,...), initial (--x0 plant state, no input). --channels 1,2
selects the driven plant inputs (1-based). --report DIR writes report.md, report.html,
response.png, timeseries.csv (or .npz with --format npz) and metrics.json; --json PATH writes the
metrics JSON (--json - prints it on stdout). Without --scenario the run repeats the scenario the
controller file records in design.scenario (higs design writes it), else a 10 Hz pulse.

Exit codes: 0 run done (metrics printed); 1 the run diverged (nothing written) or a check failed;
2 bad input or option (one line names the file or option, the field and what was expected)."""

def register(app: typer.Typer) -> None:
    @app.command("simulate", help=HELP, context_settings=LENIENT_CONTEXT)
    @one_line_errors
    def simulate_cmd(
        ctx: typer.Context,
        plant_file: Path = typer.Argument(..., metavar="PLANT", help="Plant file (YAML) or bundled name.",
                                          show_default=False),
        controller: Optional[Path] = typer.Option(None, "--controller", metavar="CTRL", help="Controller file (YAML).",
                                                  show_default=False),
        scenario: Optional[str] = typer.Option(None, "--scenario", metavar="KIND",
                                               help="pulse | step | sine | chirp | file | initial "
                                                    "[default: the controller file's design.scenario, else pulse]."),
        duration: Optional[float] = typer.Option(None, "--duration", metavar="S",
                                                 help="Run length, s [default: the design scenario's, else 0.2]."),
        engine: str = typer.Option("discrete", "--engine", metavar="discrete|continuous",
                                   help="Sampled loop as the device runs it, or the exact hybrid loop."),
        report: Optional[Path] = typer.Option(None, "--report", metavar="DIR",
                                              help="Write report.md, report.html, response.png, timeseries.csv, "
                                                   "metrics.json to DIR."),
        out: Optional[Path] = typer.Option(None, "--out", hidden=True, help="Deprecated alias of --report."),
        json_path: Optional[Path] = typer.Option(None, "--json", metavar="PATH", help="Write the metrics JSON here "
                                                "('-': stdout, the tables go to stderr).", show_default=False),
        fmt: str = typer.Option("csv", "--format", metavar="csv|npz", help="Time series format with --report."),
        amplitude: Optional[float] = typer.Option(None, "--amplitude", metavar="A",
                                                  help="Signal amplitude, plant input units [default 0.1]."),
        pulse_hz: Optional[float] = typer.Option(None, "--pulse-hz", metavar="HZ",
                                                 help="Pulse/sine frequency, chirp start, Hz [default 10]."),
        frequency_hz: Optional[float] = typer.Option(None, "--frequency-hz", hidden=True,
                                                     help="Deprecated alias of --pulse-hz."),
        duty: Optional[float] = typer.Option(None, "--duty", metavar="D", help="Pulse duty cycle in (0, 1) [default 0.5]."),
        f1_hz: Optional[float] = typer.Option(None, "--f1-hz", metavar="HZ",
                                              help="Chirp end frequency, Hz [default: 1.5x the plant's highest mode, "
                                                   "below Nyquist/2]."),
        start: Optional[float] = typer.Option(None, "--start", metavar="S", help="Step/pulse start time, s [default 0]."),
        input_file: Optional[Path] = typer.Option(None, "--input-file", metavar="CSV",
                                                 help="CSV t,w1,... for --scenario file.", show_default=False),
        x0: Optional[str] = typer.Option(None, "--x0", metavar="X,...",
                                         help="Initial plant state, comma list (--scenario initial).", show_default=False),
        channels: Optional[str] = typer.Option(None, "--channels", metavar="I,...",
                                               help="Driven plant inputs, 1-based comma list [default all].",
                                               show_default=False),
        sample_rate: Optional[float] = typer.Option(None, "--sample-rate-hz", metavar="HZ",
                                                    help="Override the sample rate, Hz [default: the implementation's]."),
        delay: Optional[int] = typer.Option(None, "--delay-samples", metavar="N",
                                            help="Override the computation delay, samples [default: the implementation's]."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress and no tables; files and exit code only."),
    ) -> None:
        reject_extra_args(ctx, "simulate")
        output_mode(json_path, quiet)
        if plant_file is None:
            fail("command line: PLANT: missing plant file (higs simulate PLANT --controller CTRL)", 2)
        if controller is None:
            fail("command line: --controller: missing controller file", 2)
        if fmt not in ("csv", "npz"):
            fail(f"command line: --format: expected csv or npz, got {fmt!r}", 2)
        if engine not in ("discrete", "continuous"):
            fail(f"command line: --engine: expected discrete or continuous, got {engine!r}", 2)
        if report is not None and out is not None:
            fail("command line: --out: give --report only (--out is its old name)", 2)
        for value, opt in ((duration, "--duration"), (amplitude, "--amplitude"), (pulse_hz, "--pulse-hz"),
                           (frequency_hz, "--frequency-hz"), (duty, "--duty"), (f1_hz, "--f1-hz"), (start, "--start"),
                           (sample_rate, "--sample-rate-hz")):
            if value is not None and not math.isfinite(value):
                fail(f"command line: {opt}: expected a finite number, got {value}", 2)
        _run(plant_file, controller, scenario, duration, engine, report if out is None else out, json_path, fmt,
             amplitude, pulse_hz if pulse_hz is not None else frequency_hz, duty, f1_hz, start, input_file, x0,
             channels, sample_rate, delay, "--out" if out is not None else "--report")


def _run(plant_file, ctrl_file, kind, duration, engine, out, json_path, fmt, amplitude, frequency_hz, duty, f1_hz,
         start, input_file, x0, channels, sample_rate, delay, out_option="--report") -> None:
    from higs_cli import api
    from higs_cli.errors import InputError
    from higs_cli.io.atomic import write_json
    from higs_cli.io.files import check_controller_fits, load_controller, load_plant

    plant = load_plant(plant_file)
    ctrl = load_controller(ctrl_file)
    check_controller_fits(plant, ctrl, ctrl_file)
    if plant.ss is None:
        raise InputError(plant_file, "state_space", "simulation needs a state-space model (this plant has only FRD data)")
    fs = sample_rate
    if fs is not None and not 0 < fs <= 1e9:
        raise InputError("command line", "--sample-rate-hz", f"expected a rate in (0, 1e9] Hz, got {fs:g}")
    d = delay
    if d is not None and not 0 <= d <= 1000:
        raise InputError("command line", "--delay-samples", f"expected a whole number 0..1000, got {delay}")
    # the API's scenario rules (design.scenario defaults, chirp end): the same run as higs_cli.simulate
    override = api.implementation_override(None, fs, d)
    sc, origin = api.experiment_scenario(
        plant, ctrl, kind, engine=engine, implementation=override, duration=duration, amplitude=amplitude,
        frequency_hz=frequency_hz, duty=duty, f1_hz=f1_hz, start_s=start,
        input_file=None if input_file is None else str(input_file), x0=x0, channels=channels)
    imp = plant.implementation.merged(ctrl.implementation).merged(override)
    err = stderr_console()
    if origin:
        err.print(f"note: scenario {esc(origin)}")
    if sc.kind == "file" and channels is None and plant.ss.n_inputs > 1 and _one_column(input_file):
        err.print(f"note: {esc(input_file)} has one input column: it drives all {plant.ss.n_inputs} plant inputs "
                  "(--channels 1 drives the first only)")
    long_run = engine == "continuous" or (imp.sample_rate_hz or 0) * sc.duration_s > 2e6
    if long_run and not err.quiet:
        from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

        with Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
                      console=err, transient=True) as bar:
            task = bar.add_task("simulating", total=None)
            res = api.simulate(plant, ctrl, sc, engine=engine, implementation=override,
                               progress=lambda msg: bar.update(task, description=f"simulating: {msg}"))
    else:
        res = api.simulate(plant, ctrl, sc, engine=engine, implementation=override)
    report = res.to_dict()
    report["plant"] = plant.name
    report["plant_file"] = str(plant_file)
    report["controller_file"] = str(ctrl_file)
    if origin:
        report["scenario_origin"] = origin
    if out is not None:
        from higs_cli.report.sim_report import write_sim_report

        folder = Path(out)
        if folder.exists() and not folder.is_dir():
            raise InputError("command line", out_option, f"{out} exists and is not a folder")
        from higs_cli.io.safe_paths import report_folder

        with report_folder(folder) as tmp:  # a failure leaves no half-written folder
            write_json(tmp / "metrics.json", report)
            write_sim_report(tmp, res, plant, fmt, plant_file=str(plant_file), controller_file=str(ctrl_file),
                             scenario_origin=origin)
    if json_path is not None:
        emit_json(json_path, report)
    _print(res, out, json_path, fmt)


def _one_column(path) -> bool:
    """True when the input CSV (already validated by the loader) has a single w column."""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            return len([c for c in fh.readline(4096).split(",") if c.strip()]) == 2
    except (OSError, TypeError):
        return False



def metrics_table(result: Any):
    """A rich table: open vs closed loop per output, every number with its unit."""
    from rich.table import Table

    from higs_cli.numbers import num, vs_scale

    def ms(v):
        return "-" if v is None else num(v * 1e3, 4)

    tab = Table(title=f"{result.scenario.kind} scenario, {result.engine} engine "
                "(ts2%: worst 2 % settling after an edge; + = not settled by the next edge)", show_lines=False)
    for col in ("out", "loop", "peak", "overshoot %", "ts2% [ms]", "rise [ms]", "IAE [unit*s]", "final"):
        tab.add_column(col.replace("[", "\\["), justify="right" if col not in ("out", "loop") else "left", no_wrap=True)
    for ol, cl in zip(result.metrics["open_loop"], result.metrics["closed_loop"]):
        for name, m in (("open", ol), ("closed", cl)):
            st = ms(m.settling_time_s) + ("" if m.settled in (None, True) else "+")
            ovs = "-" if m.overshoot_pct is None else num(m.overshoot_pct, 3)
            # a final value below the round-off of the run's peak is 0 (not 5.231e-61)
            tab.add_row(esc(m.output) if name == "open" else "", name, num(m.peak), ovs, st, ms(m.rise_time_s),
                        num(m.iae), vs_scale(m.final_value, max(ol.peak, cl.peak)))
    return tab



def _print(res, out, json_path, fmt="csv") -> None:
    from higs_cli.numbers import num

    con = stdout_console()
    print_table(metrics_table(res), con)
    inv = res.invariants
    con.print(f"sector: max violation {_viol(inv['sector_max_violation'], None)}; dissipation "
              f"({inv.get('dissipation_form', '').split(':')[0]}): max violation "
              f"{_viol(inv['dissipation_max_violation'], inv.get('dissipation_relative_violation'))}")
    if "storage_W_max_increase" in inv:
        con.print(f"storage W: max increase {_viol(inv['storage_W_max_increase'], inv['storage_W_relative_max_increase'])}"
                  f"; {inv['storage_W_note']}")
    if res.dc_gain_change is not None:
        fac = ", ".join(f"{num(v, 3)}x" for v in res.dc_gain_change["factors"])
        con.print(f"DC gain w -> y rises by 1/(1 - lambda(G0 K)) = {fac} in closed loop (positive feedback)")
    for note in res.notes:
        con.print(f"note: {esc(note)}")
    if out:
        con.print(f"wrote {esc(out)}/: report.md, report.html, response.png, timeseries.{fmt}, metrics.json")
    if json_path and str(json_path) != "-":
        con.print(f"wrote {esc(json_path)}")


def _viol(absolute, relative) -> str:
    """A violation with its relative size; relative values below 1e-12 are round-off: shown as 0."""
    from higs_cli.numbers import num

    if relative is None:
        return "0" if absolute <= 1e-300 else num(absolute, 3)
    if relative <= 1e-12:
        return f"0 (round-off: relative {num(relative, 1)} < 1e-12)" if relative > 1e-300 else "0"
    return f"{num(absolute, 3)} (relative {num(relative, 2)})"
