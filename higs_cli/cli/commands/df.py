"""`higs df`: the HIGS describing function (and higher harmonics) at chosen frequencies."""

from __future__ import annotations

import math
import sys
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
)

HELP = """Describing function of one HIGS (gain K, integrator frequency W rad/s) at given frequencies.

Prints magnitude and phase of the first harmonic (closed form, Deenen et al. 2017) per frequency;
--harmonics adds odd higher harmonics (even ones are zero), --sample-rate-hz adds the sampled
(integrate-then-project) HIGS computed from its simulated steady state. --plot draws the DF against
the linear integrator W/(jw) and the Clegg limit (1.62 W/w, -38.1 deg); without --freq-hz /
--freq-rad-s it uses seven points two decades either side of the corner omega_h / k_h.

Exit codes: 0 done; 2 bad or missing option (one line names it)."""

def _number(text: Optional[str], option: str, *, positive: bool, allow_zero: bool = False) -> float:
    if text is None:
        fail(f"command line: {option}: missing (expected a number)", 2)
    try:
        x = float(text)  # type: ignore[arg-type]
    except ValueError:
        fail(f"command line: {option}: expected a number, got {text!r}", 2)
    if not math.isfinite(x) or (positive and (x < 0 or (x == 0 and not allow_zero))):
        rel = ">= 0" if allow_zero else "> 0"
        fail(f"command line: {option}: expected a finite number {rel}, got {text}", 2)
    return x


def _list(text: str, option: str) -> list[float]:
    items = [s.strip() for s in text.split(",")]
    if not items or any(s == "" for s in items):
        fail(f"command line: {option}: expected a comma-separated list of numbers, got {text!r}", 2)
    if len(items) > 100000:
        fail(f"command line: {option}: at most 100000 frequencies expected", 2)
    return [_number(s, option, positive=True) for s in items]


def default_frequencies_rad_s(k_h: float, omega_h: float) -> list[float]:
    """Seven points, two decades either side of the DF's corner omega = omega_h / k_h (rad/s).

    The DF depends on omega only through k_h omega / omega_h: well below the corner the HIGS
    stays in gain mode (D -> k_h), well above it tends to the Clegg limit 1.62 omega_h / omega.
    """
    corner = omega_h / k_h if omega_h > 0 else 100.0
    return [corner * 10 ** (e / 1.5) for e in range(-3, 4)]


def parse_harmonics(text: Optional[str]) -> tuple[int, ...]:
    if text is None:
        return ()
    out = []
    for s in text.split(","):
        s = s.strip()
        if not s.isdigit() or not 1 <= int(s) <= 99:
            fail(f"command line: --harmonics: expected a comma list of integers 1..99, got {text!r}", 2)
        out.append(int(s))
    return tuple(dict.fromkeys(out))


def register(app: typer.Typer) -> None:
    @app.command("df", help=HELP, context_settings=LENIENT_CONTEXT)
    @one_line_errors
    def df_cmd(
        ctx: typer.Context,
        k_h: Optional[float] = typer.Option(None, "--k-h", metavar="K", help="HIGS gain k_h > 0.", show_default=False),
        omega_h: Optional[float] = typer.Option(None, "--omega-h", metavar="W", help="Integrator frequency omega_h >= 0 (rad/s).",
                                              show_default=False),
        freq_hz: Optional[str] = typer.Option(None, "--freq-hz", metavar="F,...", help="Comma list of frequencies in Hz.",
                                              show_default=False),
        freq_rad_s: Optional[str] = typer.Option(None, "--freq-rad-s", metavar="F,...", help="Comma list of frequencies in rad/s.",
                                                 show_default=False),
        harmonics: Optional[str] = typer.Option(None, "--harmonics", metavar="N,...", help="Comma list of harmonic orders, e.g. 1,3,5.",
                                                show_default=False),
        sample_rate_hz: Optional[float] = typer.Option(None, "--sample-rate-hz", metavar="FS",
                                                     help="Also the sampled HIGS DF at this rate.", show_default=False),
        json_path: Optional[str] = typer.Option(None, "--json", metavar="PATH", help="Write the table as JSON.", show_default=False),
        plot: Optional[str] = typer.Option(None, "--plot", metavar="PNG", help="Write a Bode plot PNG.", show_default=False),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="No table; files only."),
    ) -> None:
        reject_extra_args(ctx, "df")
        k = _number(k_h, "--k-h", positive=True)
        wh = _number(omega_h, "--omega-h", positive=True, allow_zero=True)
        output_mode(json_path, quiet)
        if freq_hz is not None and freq_rad_s is not None:
            fail("command line: --freq-hz: give only one of --freq-hz and --freq-rad-s", 2)
        if freq_hz is None and freq_rad_s is None:
            if plot is None:
                fail("command line: --freq-hz: missing (or --freq-rad-s; with --plot a default range is used)", 2)
            freqs = default_frequencies_rad_s(k, wh)
        else:
            freqs = [2 * math.pi * f for f in _list(freq_hz, "--freq-hz")] if freq_hz is not None \
                else _list(freq_rad_s, "--freq-rad-s")  # type: ignore[arg-type]
            if not all(math.isfinite(w) for w in freqs):  # 2 pi f overflows for f near 1e308
                fail(f"command line: --freq-hz: expected frequencies below {sys.float_info.max / (2 * math.pi):.4g} Hz "
                     f"(2 pi f must be a finite number of rad/s), got {freq_hz}", 2)
        harm = parse_harmonics(harmonics)
        fs = _number(sample_rate_hz, "--sample-rate-hz", positive=True) if sample_rate_hz is not None else None
        if fs is not None and max(freqs) >= math.pi * fs:
            fail(f"command line: --sample-rate-hz: frequency {max(freqs) / (2 * math.pi):g} Hz is at or above Nyquist "
                 f"({fs / 2:g} Hz)", 2)
        for opt, path in (("--json", json_path), ("--plot", plot)):
            if path is not None and (path.strip() == "" or path.endswith(("/", "\\"))):
                fail(f"command line: {opt}: expected a file path, got {path!r}", 2)
        from higs_cli.io.safe_paths import check_output

        check_output(json_path, what="--json file")  # a folder as output: one line before computing
        check_output(plot, what="--plot file")
        if plot is not None:  # refuse an image type matplotlib cannot write before computing anything
            from higs_cli.report.figures import image_suffixes

            suffix = Path(plot).suffix.lstrip(".").lower() or "png"
            if suffix not in image_suffixes():
                fail(f"command line: --plot: cannot write a .{suffix} image; expected one of "
                     f"{', '.join('.' + s for s in image_suffixes())}", 2)

        from higs_cli.freq.element import df_table

        result = df_table(k, wh, freqs, harm, fs)
        _render(result)
        if json_path is not None:
            emit_json(json_path, result)
        if plot is not None:
            from higs_cli.report.freq_report import write_df_plot

            write_df_plot(result, plot)


def _render(result) -> None:
    import numpy as np
    from rich.table import Table

    title = f"HIGS describing function: k_h = {result.k_h:g}, omega_h = {result.omega_h:g} rad/s"
    if result.sampled is not None:
        title += f"; Ds sampled at {result.sample_rate_hz:g} Hz"
    table = Table(title=title)
    for col in ("f \\[Hz]", "kh*w/wh", "|D|", "arg D [deg]".replace("[", "\\[")):
        table.add_column(col, justify="right")
    harm = sorted(result.harmonics)
    for n in harm:
        table.add_column(f"|H{n}/H1|", justify="right")
        table.add_column(f"arg H{n} \\[deg]", justify="right")
    if result.sampled is not None:
        table.add_column("|Ds|", justify="right")
        table.add_column("arg Ds \\[deg]", justify="right")
        table.add_column("|Ds-D|/|D|", justify="right")
    h1 = result.first
    for i, w in enumerate(result.frequency_rad_s):
        ratio = f"{result.k_h * w / result.omega_h:.4g}" if result.omega_h > 0 else "inf"
        row = [f"{w / (2 * np.pi):.6g}", ratio, f"{abs(h1[i]):.5g}", f"{np.degrees(np.angle(h1[i])):.3f}"]
        for n in harm:
            hn = result.harmonics[n][i]
            row += [f"{abs(hn) / abs(h1[i]):.4f}" if abs(h1[i]) > 0 else "-", f"{np.degrees(np.angle(hn)):.1f}"]
        if result.sampled is not None:
            s = result.sampled[i]
            rel = abs(s - h1[i]) / abs(h1[i]) if abs(h1[i]) > 0 else float("nan")
            row += [f"{abs(s):.5g}", f"{np.degrees(np.angle(s)):.3f}", f"{rel:.3%}"]
        table.add_row(*row)
    print_table(table)
