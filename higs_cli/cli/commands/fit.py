"""`higs fit PLANT`: an NI state-space model from the plant file's frequency-response data."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from higs_cli.cli.commands.common import LENIENT_CONTEXT, one_line_errors, reject_extra_args, stderr_console, stdout_console
from higs_cli.verdicts import is_ni, is_positive

HELP = """Fit a negative-imaginary (NI) state-space model to the measured frequency response in
PLANT (a plant file with an frd block).

Poles: relaxed vector fitting with common poles for all channels (frequencies normalised,
unstable poles reflected). Order: --modes / --order, or the smallest mode count whose misfit is
within 1.25x of the best tried (counts tried upward from the number of resonance peaks).

--method modal (default): G = D + sum R_k w_k^2/(s^2 + 2 z_k w_k s + w_k^2) + sum R_j a_j/(s + a_j)
with every R symmetric PSD (NI by construction; a rigid-body term R_0/s^2 when the data demand
it); residues by weighted least squares (cvxpy + Clarabel), then projected onto the PSD cone
exactly. --method kyp: general residues with the NI lemma imposed, re-checked and repaired.

The fitted model is always certified (a certify run). -o writes a plant file with the model at
full precision and the frd block kept, so `higs certify MODEL.yaml` also reports model/data
agreement; then `higs design MODEL.yaml` designs on the model (the guarantee is for the model).

Exit codes: 0 model fitted and certified ni/strictly_ni; 1 no NI model (refusal, or certify
disagrees); 2 bad input or usage (one line names the file, the field and what was expected)."""


def _band(text: str):
    from higs_cli.errors import InputError

    try:
        lo, hi = (float(v) for v in text.split(":"))
    except ValueError:
        raise InputError("command line", "--band", f"expected LO:HI in rad/s, got {text!r}") from None
    return lo, hi


def register(app: typer.Typer) -> None:
    @app.command("fit", help=HELP, context_settings=LENIENT_CONTEXT)
    @one_line_errors
    def fit_cmd(
        ctx: typer.Context,
        plant_file: Path = typer.Argument(..., metavar="PLANT", help="Plant file with an frd block (PLANT, as in every command).",
                                          show_default=False),
        order: Optional[int] = typer.Option(None, "--order", metavar="N", help="Total number of common poles (2 per mode)."),
        modes: Optional[int] = typer.Option(None, "--modes", metavar="N", help="Number of second-order modes."),
        method: str = typer.Option("modal", "--method", metavar="METHOD", help="modal (NI by construction) | kyp (NI lemma)."),
        band: Optional[str] = typer.Option(None, "--band", metavar="LO:HI", help="Fit only this band, rad/s."),
        out: Optional[Path] = typer.Option(None, "-o", "--output", metavar="MODEL.yaml",
                                           help="Write the fitted model as a plant file (frd block kept)."),
        json_path: Optional[Path] = typer.Option(None, "--json", metavar="PATH", help="Write the result as JSON."),
        report_dir: Optional[Path] = typer.Option(None, "--report", metavar="DIR",
                                                  help="Write report.md, report.html, bode.png and misfit.png to DIR."),
        feedthrough: bool = typer.Option(False, "--feedthrough", help="Also fit a symmetric constant D."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
    ) -> None:
        reject_extra_args(ctx, "fit")
        import warnings

        from higs_cli.errors import InputError
        from higs_cli.io.files import load_plant

        warnings.filterwarnings("ignore", module="cvxpy")
        if order is not None and modes is not None:
            raise InputError("command line", "--order", "give --order or --modes, not both")
        plant = load_plant(plant_file)
        src = plant.source_file or str(plant_file)
        if plant.frd is None:
            raise InputError(src, "frd", "missing: higs fit needs measured frequency-response data (an frd block)")
        res = _run(plant, order, modes, method, _band(band) if band else None, feedthrough, quiet)
        model_file = None
        if out is not None:
            from dataclasses import replace

            from higs_cli import __version__
            from higs_cli.io.atomic import write_text
            from higs_cli.io.model_file import fitted_plant_yaml, frd_block

            text = fitted_plant_yaml(res, frd_block(plant_file, out), tool_version=__version__,
                                     inputs=plant.inputs, outputs=plant.outputs)
            write_text(out, text)
            model_file = str(out)
            res = replace(res, model_file=model_file)
        if json_path is not None:
            from higs_cli.cli.commands.common import emit_json

            emit_json(json_path, res.to_dict())  # '-': stdout
        if report_dir is not None:
            from higs_cli.io.safe_paths import report_folder
            from higs_cli.report.fit_report import write_fit_report

            with report_folder(report_dir) as folder:  # a failure leaves no half-written folder
                write_fit_report(res, folder)
        _summary(res, out, report_dir)
        raise typer.Exit(0 if is_positive(res.certify.verdict) else 1)

    def _run(plant, order, modes, method, band, feedthrough, quiet):
        from higs_cli.fit import fit_frd

        name = f"{plant.name}_fit"
        if quiet:
            return fit_frd(plant.frd, modes=modes, order=order, method=method, band=band, name=name,
                           feedthrough=feedthrough)
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                      console=stderr_console(), transient=True) as bar:
            task = bar.add_task("vector fitting", total=None)

            def progress(it: int, total: int, rms: float) -> None:
                bar.update(task, completed=it, total=total, description=f"vector fitting (rms {rms:.3g})")

            return fit_frd(plant.frd, modes=modes, order=order, method=method, band=band, name=name,
                           progress=progress, feedthrough=feedthrough)


def _summary(res, out, report_dir) -> None:
    from rich.table import Table

    from higs_cli.cli.markup import markup_text as escape  # rich markup and control characters
    from higs_cli.cli.tables import print_table

    con = stdout_console()
    cert = res.certify
    con.print(f"[bold]{escape(res.plant.name)}[/]: {res.method} fit, order {res.order} "
              f"({res.plant.ss.n_states} states); {escape(res.order_rule)}")
    t = Table(header_style="bold")
    for col in ("pole", "freq [rad/s]", "freq [Hz]", "zeta"):
        t.add_column(col, justify="right")
    for i, p in enumerate(res.poles, 1):
        t.add_row(f"{i} {p.kind}", f"{p.freq_rad_s:.6g}", f"{p.freq_rad_s / 6.283185307179586:.6g}", f"{p.zeta:.4g}")
    print_table(con, t)
    m = res.misfit
    con.print(f"misfit |G_model - G_data| / |G_data|: median {m['median_rel']:.3g}, max {m['max_rel']:.3g}")
    mt = Table(title="misfit per channel", header_style="bold")
    for col in ("channel", "median", "max"):
        mt.add_column(col, justify="right")
    for ch, v in m["per_channel"].items():
        mt.add_row(escape(ch), f"{v['median_rel']:.3g}", f"{v['max_rel']:.3g}")
    print_table(con, mt)
    for b in res.data_not_ni_bands:
        con.print(f"[yellow]data not NI[/] from {b['lo_rad_s']:.6g} to {b['hi_rad_s']:.6g} rad/s (worst "
                  f"lambda_min {b['worst']:.3g} at {b['at_rad_s']:.6g} rad/s): the NI model's median misfit there is "
                  f"{b['misfit_ni_median']:.3g} against {b['misfit_unconstrained_median']:.3g} without NI")
    for n in res.notes:
        con.print(f"[dim]note: {escape(n)}[/]")
    style = "green" if is_ni(cert.verdict) else "bold red"
    con.print(f"[{style}]certify (fitted model): {cert.verdict}[/] - {escape(cert.headline or cert.summary)}")
    if out is not None:
        con.print(f"model file: {escape(out)} (next: higs certify {escape(out)}; higs design {escape(out)})")
    if report_dir is not None:
        con.print(f"report: {escape(report_dir)}/report.md, {escape(report_dir)}/report.html")
