"""`higs certify PLANT`: is the plant negative imaginary? Every check with its numbers."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from higs_cli.cli.commands.common import emit_json, one_line_errors, output_mode, print_table, stderr_console, stdout_console
from higs_cli.verdicts import Verdict, is_positive

HELP = """Certify that a plant is negative imaginary (NI), strictly NI, or NI within the precision
of its printed matrices.

Checks: square, stable, minimal, det A, D = D^T, G(0), CB + B^T C^T and the next Markov terms,
the exact frequency test (candidates from the modal partial fractions, or the even pencil,
confirmed by sign checks and root finding), the
NI-lemma LMI (checked independently), strict NI, measured data over their band, and, when the
plant file gives `precision`, a search for an NI plant inside the precision box.

Verdicts: strictly_ni, ni, ni_within_precision, undecided, not_ni. undecided: the given numbers
cannot decide NI at their own round-off level (e.g. a pole whose side of the imaginary axis, or a
violation whose sign, is within what rounding the entries can move); the JSON says which check
and with what radius (pole_clusters, edge_limited_by_roundoff).

Exit codes: 0 strictly_ni or ni; 1 ni_within_precision, undecided or not_ni; 2 bad input or usage
(one line names the file, the field and what was expected).

Loop mode (`--controller CTRL [--engine continuous|discrete]`): is the closed loop with this HIGS
stable for every omega_h, NI plant or not? Verdicts: certified (exit 0), not_certified (exit 1),
undecided (exit 1: a certificate found in modal coordinates fails its re-check in the plant's
coordinates), certified_on_measured_band (FRD-only plants, exit 1: the data cannot show the rest of
the axis). Evidence: multipliers (tau, nu), the SPR margin of Z = T - TKG + sNG and where it is
smallest, both LMIs re-checked in the plant's coordinates (diagonally scaled, 50 digits where float64
cannot decide), the certified gain range along K_h (every smaller scale is certified too); JSON key
`loop`. `--at-omega-h` / `--omega-h-range LO,HI` add the certificate for that omega_h (continuous
engine, JSON `loop.fixed_omega_h`); the exit code is then 0 when either certificate holds.

Family mode (`--family`, docs/families.md): NI or, with `--controller`, the continuous loop certificate
for every member of the plant file's `family:` block (modal scale intervals or member files). Verdicts
(`family_verdict`): certified (exit 0), not_certified, undecided, certified_on_measured_band (FRD
members), exit 1; JSON key `family`."""

_STYLE = {Verdict.STRICTLY_NI: "bold green", Verdict.NI: "green", Verdict.NI_WITHIN_PRECISION: "yellow",
          Verdict.UNDECIDED: "magenta", Verdict.NOT_NI: "bold red"}


def _fmt(v) -> str:
    from higs_cli.numbers import num

    return num(v, 6)


def _band_hz(b) -> str:
    """The band in Hz (measured data are usually given in Hz), 7 digits like the rad/s edges."""
    import math

    def hz(v, which):
        if v is None:  # 0, inf or round-off, as the rad/s columns say (an undecided edge is not inf)
            t = b.edge_text(which)
            return "round-off" if t.startswith("round-off") else t
        return f"{v / (2 * math.pi):.7g}"

    return f"{hz(b.lo_rad_s, 'lo')} - {hz(b.hi_rad_s, 'hi')}"


def register(app: typer.Typer) -> None:
    @app.command("certify", help=HELP)
    @one_line_errors
    def certify_cmd(
        plant_file: Path = typer.Argument(..., metavar="PLANT", help="Plant file (YAML)."),
        json_path: Optional[Path] = typer.Option(None, "--json", metavar="PATH",
                                                 help="Write the result as JSON ('-': stdout, the tables go to stderr)."),
        report_dir: Optional[Path] = typer.Option(None, "--report", metavar="DIR",
                                                  help="Write report.md, report.html and PNG plots to DIR."),
        controller_file: Optional[Path] = typer.Option(None, "--controller", metavar="CTRL",
                                                       help="Certify the closed loop with this HIGS controller "
                                                            "(every omega_h) instead of the plant alone."),
        engine: Optional[str] = typer.Option(None, "--engine", metavar="continuous|discrete",
                                             help="Loop to certify with --controller: the continuous HIGS loop or "
                                                  "the sampled loop (default: discrete when the plant has an "
                                                  "implementation block)."),
        at_omega_h: bool = typer.Option(False, "--at-omega-h",
                                        help="With --controller: also certify the loop for the controller's own "
                                             "omega_h (continuous engine; JSON loop.fixed_omega_h)."),
        omega_h_range: Optional[str] = typer.Option(None, "--omega-h-range", metavar="LO,HI",
                                                    help="With --controller: also certify the loop for every "
                                                         "omega_h in [LO, HI] rad/s (continuous engine)."),
        family: bool = typer.Option(False, "--family",
                                    help="Certify every member of the plant file's family: block (NI, or the "
                                         "continuous loop with --controller); JSON key family."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress and no tables; exit code and files only."),
    ) -> None:
        import warnings

        from rich.table import Table

        from higs_cli.cli.markup import markup_text as escape  # rich markup and control characters
        from higs_cli.io.files import load_plant
        from higs_cli.ni import certify

        warnings.filterwarnings("ignore", module="cvxpy")
        output_mode(json_path, quiet)
        if family:
            from higs_cli.cli.commands.certify_family import run_family_certify

            run_family_certify(plant_file, controller_file, json_path, engine)
        plant = load_plant(plant_file)
        if controller_file is not None or engine is not None or at_omega_h or omega_h_range is not None:
            from higs_cli.cli.commands.certify_loop import run_loop_certify

            run_loop_certify(plant, controller_file, engine, json_path, report_dir, at_omega_h, omega_h_range)
        with stderr_console().status(f"certifying {escape(plant.name)} (frequency test, NI-lemma LMI)"):
            res = certify(plant)  # seconds on a busy machine: a spinner says it is working
        con = stdout_console()
        tab = Table(title=f"NI certification of {escape(res.plant)} ({res.shape[0]}x{res.shape[1]})", show_lines=False)
        tab.add_column("check")
        tab.add_column("result")
        tab.add_column("value", justify="right")
        tab.add_column("detail", overflow="fold")
        for c in res.checks:
            skipped = c.detail.startswith("not attempted")
            mark = "[dim]n/a[/]" if skipped else ("[green]pass[/]" if c.passed else "[red]FAIL[/]")
            tab.add_row(escape(c.name), mark, _fmt(c.value), escape(c.detail))
        print_table(tab, con)
        if res.violation_bands:
            bt = Table(title="violation bands of j(G - G*)")
            for col in ("from [rad/s]", "to [rad/s]", "band [Hz]", "worst", "at [rad/s]", "source", "probable cause"):
                col = escape(col)
                bt.add_column(col)
            for b in res.violation_bands:
                bt.add_row(b.edge_text("lo"), b.edge_text("hi"), _band_hz(b),
                           f"{b.worst:.4g}", f"{b.at_rad_s:.6g}", escape(b.source), escape(b.cause))
            print_table(bt, con)
        for n in res.notes:
            con.print(f"note: {escape(n)}")
        con.print(escape(res.summary))
        con.print(f"[{_STYLE[res.verdict]}]verdict: {res.verdict}[/] - {escape(res.headline)}")
        if json_path is not None:
            emit_json(json_path, res)
        if report_dir is not None:
            from higs_cli.io.safe_paths import report_folder
            from higs_cli.report.certify_report import write_certify_report

            with report_folder(report_dir) as folder:  # a failure leaves no half-written folder
                write_certify_report(res, plant, folder)
            con.print(f"report written to {escape(report_dir)}/report.md, report.html")
        raise typer.Exit(0 if is_positive(res.verdict) else 1)
