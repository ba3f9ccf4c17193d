"""`higs freq`: open loop vs describing-function closed loop of a plant with a HIGS controller."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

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

HELP = """Frequency response of PLANT in open loop and in positive feedback with the HIGS controller.

The HIGS is replaced by its describing function D(jw) (first harmonic), so the closed loop is
(I - G D)^-1 G per frequency, from the model and/or the measured FRD data (FRD-only plants work).
Prints the resonance peak of each channel, open vs closed loop and its reduction, and checks that
the eigenvalue loci of G(jw)D(jw) stay clear of 1 (min |1 - lambda| > --clearance, and
det(I - G D) makes no net turn over the grid, refined until no phase step exceeds 45 deg).
--engine discrete (the default when a sample rate is known, as in simulate) uses the sampled
HIGS at the implementation's sample rate followed by a zero-order hold and the implementation's
delay; --engine continuous the continuous HIGS. Without --controller: the open-loop Bode view
of the plant (model and/or data). A describing-function argument, not a stability proof.

Exit codes: 0 done, eigenloci clear of 1; 1 an eigenlocus comes within --clearance of 1 or
encircles it;
2 bad input (one line names the file, the field and what was expected)."""

def register(app: typer.Typer) -> None:
    @app.command("freq", help=HELP, context_settings=LENIENT_CONTEXT)
    @one_line_errors
    def freq_cmd(
        ctx: typer.Context,
        plant_path: Path = typer.Argument(..., metavar="PLANT", help="Plant file (YAML) or bundled name.",
                                          show_default=False),
        controller: Optional[Path] = typer.Option(None, "--controller", metavar="CTRL",
                                                 help="Controller file (YAML) [default: none, the open-loop Bode view].",
                                                 show_default=False),
        engine: Optional[str] = typer.Option(None, "--engine", metavar="continuous|discrete",
                                             help="DF of the continuous HIGS, or of the sampled HIGS + ZOH + delay "
                                                  "[default: discrete when a sample rate is known, as simulate]."),
        sampled: bool = typer.Option(False, "--sampled", hidden=True, help="Deprecated: --engine discrete."),
        report: Optional[Path] = typer.Option(None, "--report", metavar="DIR",
                                              help="Write report.md, report.html and PNGs here.", show_default=False),
        json_path: Optional[Path] = typer.Option(None, "--json", metavar="PATH",
                                                help="Write the result as JSON ('-': stdout).", show_default=False),
        points: int = typer.Option(1500, "--points", metavar="N", min=10, max=200000,
                                   help="Log-grid points for a model (FRD uses its own grid)."),
        clearance: float = typer.Option(0.1, "--clearance", metavar="D", min=0.0, max=1e6,
                                        help="Required min |1 - lambda| of the eigenloci."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress and no tables; exit code and files only."),
    ) -> None:
        reject_extra_args(ctx, "freq")
        output_mode(json_path, quiet)
        if plant_path is None:
            fail("command line: missing PLANT (a plant file)", 2)
        if engine not in (None, "continuous", "discrete"):
            fail(f"command line: --engine: expected continuous or discrete, got {engine!r}", 2)
        if sampled and engine == "continuous":
            fail("command line: --sampled: contradicts --engine continuous", 2)

        from higs_cli.io.files import check_controller_fits, load_controller, load_plant

        plant = load_plant(plant_path)
        if controller is None:
            _open_loop(plant, points, json_path, report)
            return
        from higs_cli.api import frequency_response

        ctrl = load_controller(controller)
        check_controller_fits(plant, ctrl, controller)
        if engine is None and sampled:
            engine = "discrete"
        # the API's default engine (discrete when a sample rate is known): the same numbers as higs_cli.frequency_response
        with stderr_console().status("frequency response (HIGS describing function)"):
            result = frequency_response(plant, ctrl, engine=engine, points=points, clearance=clearance)
        _render(result)
        if json_path is not None:
            emit_json(json_path, result)
        if report is not None:
            from higs_cli.io.safe_paths import report_folder
            from higs_cli.report.freq_report import write_freq_report

            with report_folder(report) as folder:  # a failure leaves no half-written folder
                write_freq_report(result, folder)
            stdout_console().print(f"report: {esc(Path(report) / 'report.html')}, {esc(Path(report) / 'report.md')}")
        raise typer.Exit(0 if result.passed else 1)


def _open_loop(plant, points, json_path, report) -> None:
    """``higs freq PLANT``: the plant's own Bode view (model and/or data), peaks per channel."""
    from rich.table import Table

    from higs_cli.freq.loop import plant_response
    from higs_cli.numbers import fixed
    from higs_cli.report.freq_report import open_loop_peaks

    names = plant.output_names()
    responses = plant_response(plant, points)
    rows = open_loop_peaks(responses, names)
    table = Table(title=f"{esc(plant.name)}: open loop (no controller given)")
    for col in ("source", "ch", "peak dB", "at Hz", "low-f dB", "at Hz"):
        table.add_column(col, justify="left" if col in ("source", "ch") else "right")
    for r in rows:
        table.add_row(esc(r["source"]), esc(r["channel"]), fixed(r["peak_db"], 2), fixed(r["peak_hz"], 1),
                      fixed(r["low_f_db"], 2), fixed(r["low_f_hz"], 3))
    print_table(table)
    if json_path is not None:
        emit_json(json_path, {"plant": plant.name, "channels": list(names), "open_loop_peaks": rows,
                              "responses": [{"source": s, "frequency_hz": (w / (2 * 3.141592653589793)).tolist(),
                                             "re": G.real.tolist(), "im": G.imag.tolist()} for s, w, G in responses]})
    if report is not None:
        from higs_cli.io.safe_paths import report_folder
        from higs_cli.report.freq_report import write_open_loop_report

        with report_folder(report) as folder:  # a failure leaves no half-written folder
            write_open_loop_report(plant.name, names, responses, folder)
        stdout_console().print(f"report: {esc(Path(report) / 'report.html')}, {esc(Path(report) / 'report.md')}")


def _render(result) -> None:
    from rich.table import Table

    con = stdout_console()
    table = Table(title=f"{esc(result.plant)}: resonance peaks, open loop vs DF closed loop ({result.df_kind})")
    cols = ("source", "ch", "OL peak dB", "at Hz", "CL peak dB", "at Hz", "reduction dB", "low-f OL/CL dB")
    for col in cols:
        table.add_column(col, justify="left" if col in ("source", "ch") else "right")
    for r in result.responses:
        for p in r.peaks:
            table.add_row(esc(r.source), esc(p.channel), f"{p.open_loop_peak_db:.2f}", f"{p.open_loop_peak_hz:.1f}",
                          f"{p.closed_loop_peak_db:.2f}", f"{p.closed_loop_peak_hz:.1f}",
                          f"[bold]{p.reduction_db:.2f}[/]", f"{p.open_loop_dc_db:.2f}/{p.closed_loop_dc_db:.2f}")
    print_table(table, con)
    for r in result.responses:
        e = r.eigenloci
        mark = "[green]clear[/]" if e.passed else "[red]NOT clear[/]"
        if not getattr(e, "winding_verified", True):
            mark = "[red]not shown clear[/] (encirclement count unverified: the grid is too coarse)"
        con.print(f"eigenloci ({esc(r.source)}): min |1 - lambda| = {e.min_distance:.4f} at {e.at_hz:.1f} Hz: "
                  f"{mark} of 1 (clearance {e.clearance:g}); det(I - G D) net turns {e.net_turns:+.3f} "
                  f"(largest step {e.max_phase_step_deg:.1f} deg)")
    for text in result.omitted:  # points above Nyquist the sampled DF cannot evaluate: never silent
        con.print(f"[yellow]note:[/] {esc(text)}")
    con.print(f"[dim]{esc(result.note)}[/]")
