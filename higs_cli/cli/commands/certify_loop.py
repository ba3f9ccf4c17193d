"""The loop mode of `higs certify` (``--controller``): printing, JSON and report for a loop certificate."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from higs_cli.cli.commands.common import fail, print_table, stdout_console
from higs_cli.verdicts import LoopVerdict, is_positive

_STYLE = {LoopVerdict.CERTIFIED: "bold green", LoopVerdict.CERTIFIED_ON_MEASURED_BAND: "yellow",
          LoopVerdict.UNDECIDED: "magenta", LoopVerdict.NOT_CERTIFIED: "bold red"}


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def _omega_range(controller, at_omega_h: bool, text: Optional[str]):
    """(lo, hi) per channel from --at-omega-h (the controller's omega_h) or --omega-h-range LO,HI."""
    import numpy as np

    if at_omega_h and text is not None:
        fail("command line: give --at-omega-h or --omega-h-range, not both", 2)
    if at_omega_h:
        w = np.asarray(controller.omega_h, float)
        return w, w
    if text is None:
        return None
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        fail(f"command line: --omega-h-range: expected LO,HI in rad/s, got {text!r}", 2)
    if not (0 < lo <= hi < float("inf")):
        fail(f"command line: --omega-h-range: expected 0 < LO <= HI (rad/s), got {text!r}", 2)
    return np.array([lo]), np.array([hi])


def run_loop_certify(plant, controller_file: Optional[Path], engine: Optional[str], json_path: Optional[Path],
                     report_dir: Optional[Path], at_omega_h: bool = False, omega_h_range: Optional[str] = None) -> None:
    """Certify the loop, print the evidence, write JSON/report, exit 0 (certified) or 1."""
    from rich.table import Table

    from higs_cli.cli.markup import markup_text as escape  # rich markup and control characters
    from higs_cli.io.files import load_controller
    from higs_cli.loop import certify_loop
    from higs_cli.ni import certify

    if controller_file is None:
        fail("command line: --engine, --at-omega-h and --omega-h-range need --controller CTRL (the loop to certify)", 2)
    if engine is not None and engine not in ("continuous", "discrete"):
        fail(f"command line: --engine: expected continuous or discrete, got {engine!r}", 2)
    controller = load_controller(controller_file)
    rng = _omega_range(controller, at_omega_h, omega_h_range)
    if rng is not None:
        if engine == "discrete":
            fail("command line: --at-omega-h / --omega-h-range: the fixed-omega_h certificate is for the "
                 "continuous engine (give --engine continuous)", 2)
        engine = "continuous"
    res = certify_loop(plant, controller, engine=engine, omega_h_range=rng)
    con = stdout_console()
    tab = Table(title=f"loop certificate of {escape(res.plant)} with {escape(controller.name or controller_file)} ({res.engine} engine)")
    for col in ("check", "result", "value", "detail"):
        tab.add_column(col, justify="right" if col == "value" else "left", overflow="fold")
    for c in res.checks:
        tab.add_row(escape(c.name), "[green]pass[/]" if c.passed else "[red]FAIL[/]", _fmt(c.value), escape(c.detail))
    print_table(tab, con)
    con.print(f"multipliers: tau = {[float(f'{t:.6g}') for t in res.tau]}, nu = {[float(f'{v:.6g}') for v in res.nu]}")
    if res.spr_margin is not None:
        con.print(f"SPR margin min lambda_min He Z = {res.spr_margin:.6g} at {_fmt(res.spr_margin_at_rad_s)} rad/s")
    if res.bands:
        bt = Table(title="which multiplier carries each band of He Z")
        for col in ("from rad/s", "to rad/s", "carrier", "min tau share", "min nu share"):
            bt.add_column(col)
        for b in res.bands:
            bt.add_row(f"{b.lo_rad_s:.4g}", f"{b.hi_rad_s:.4g}", escape(b.carrier), f"{b.min_tau_share:.3g}", f"{b.min_nu_share:.3g}")
        print_table(bt, con)
    if res.saturation:
        con.print(f"saturation: {escape(res.saturation)}")
    if res.certified_gain_scale is not None:
        con.print(f"certified gain range: c K_h for 0 < c <= {res.certified_gain_scale:.6g} "
                  f"(K_h = {list(res.k_h)})")
    if res.plant_check is not None:
        pc = res.plant_check
        con.print(f"re-check in the plant's coordinates: decrease max eig {pc.decrease_max_eig:.3g}, positivity min eig "
                  f"{pc.positivity_min_eig:.3g} ({'pass' if pc.passed else 'FAIL'}; diagonally scaled, {pc.precision})")
    for n in res.notes:
        con.print(f"note: {escape(n)}")
    if res.reason:
        con.print(f"reason: {escape(res.reason)}")
    con.print(f"[{_STYLE[res.verdict]}]loop verdict: {res.verdict}[/] ({res.engine} engine) - {escape(res.theorem)}")
    fx = res.fixed_omega_h
    if fx is not None:
        band = ", ".join(f"{a:.6g}" if a == b else f"{a:.6g}..{b:.6g}" for a, b in zip(fx.omega_h_lo, fx.omega_h_hi))
        con.print(f"[{_STYLE[fx.verdict]}]fixed omega_h verdict: {fx.verdict}[/] (omega_h = {band} rad/s; "
                  f"certified at scales {[float(f'{c:.6g}') for c in fx.scales_certified]} of the "
                  f"{len(fx.scales_checked)} checked, no claim between them)")
        if fx.reason:
            con.print(f"fixed omega_h: {escape(fx.reason)}")
    if json_path is not None:
        ni = certify(plant)
        from higs_cli.cli.commands.common import emit_json

        emit_json(json_path, {"plant": res.plant, "controller": controller.to_dict(), "loop": res.to_dict(),
                               "loop_evidence": res.evidence(), "ni": ni})
    if report_dir is not None:
        from higs_cli.io.safe_paths import report_folder
        from higs_cli.report.loop_report import write_loop_report

        with report_folder(report_dir) as folder:  # a failure leaves no half-written folder
            write_loop_report(res, plant, folder)
        con.print(f"report written to {escape(report_dir)}/report.md, report.html")
    ok = is_positive(res.verdict) or (fx is not None and is_positive(fx.verdict))
    raise typer.Exit(0 if ok else 1)
