"""The family mode of `higs certify` (``--family``): every member of the plant file's ``family:`` block."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from higs_cli.cli.commands.common import emit_json, print_table, stderr_console, stdout_console
from higs_cli.verdicts import FamilyVerdict, is_positive

_STYLE = {FamilyVerdict.CERTIFIED: "bold green", FamilyVerdict.CERTIFIED_ON_MEASURED_BAND: "yellow",
          FamilyVerdict.UNDECIDED: "magenta", FamilyVerdict.NOT_CERTIFIED: "bold red"}


def _num(v) -> str:
    return "-" if v is None else (f"{v:.6g}" if isinstance(v, float) else str(v))


def run_family_certify(plant_file: Path, controller_file: Optional[Path], json_path: Optional[Path],
                       engine: Optional[str] = None) -> None:
    """Certify NI (no controller) or the continuous loop (with one) for every member; exits."""
    from higs_cli.cli.commands.common import fail

    if engine not in (None, "continuous"):
        fail("command line: --family certifies the continuous loop only (--engine continuous)", 2)
    from rich.table import Table

    from higs_cli.api import certify_family
    from higs_cli.cli.markup import markup_text as escape
    from higs_cli.io.files import load_controller

    ctrl = load_controller(controller_file) if controller_file is not None else None
    what = "the loop certificate" if ctrl is not None else "NI"
    with stderr_console().status(f"certifying {what} for every member of {escape(Path(plant_file).stem)}"):
        res = certify_family(plant_file, ctrl)
    con = stdout_console()
    if res.modes:
        tab = Table(title=f"family of {escape(res.plant)}: modes (scales of the nominal)")
        for col in ("mode", "omega_n [rad/s]", "zeta", "frequency", "damping", "gain"):
            tab.add_column(col)
        for r in res.modes:
            tab.add_row(str(r["mode"]), f"{r['omega_n_rad_s']:.6g}", _num(r["zeta"]), str(r["frequency"]),
                        str(r["damping"]), str(r["gain"]))
        print_table(tab, con)
    if res.members:
        tab = Table(title=f"family of {escape(res.plant)}: members")
        for col in ("member", "verdict", "margin", "at [rad/s]"):
            tab.add_column(col)
        for m in res.members:
            tab.add_row(escape(m.label), str(m.verdict), _num(m.margin), _num(m.at_rad_s))
        print_table(tab, con)
    if res.worst_member is not None:
        w = res.worst_member
        con.print(f"worst member found ({escape(w.label)}): scales {escape(str(w.params))}, margin {_num(w.margin)} "
                  f"at {_num(w.at_rad_s)} rad/s, gain-mode abscissa {_num(w.gain_mode_abscissa_rad_s)} rad/s")
    if res.multipliers is not None:
        con.print(f"common multipliers: tau {res.multipliers['tau']}, nu {res.multipliers['nu_s']} s")
    if res.largest_interval_scale is not None:
        con.print(escape(f"largest interval scale certified: {res.largest_interval_scale:.4g} (intervals "
                         "[lo^s, hi^s]; checked points only)"))
    for n in res.notes:
        con.print(f"note: {escape(n)}")
    con.print(f"[{_STYLE[res.family_verdict]}]family_verdict: {res.family_verdict}[/]"
              + (f" - {escape(res.reason)}" if res.reason else ""))
    if json_path is not None:
        emit_json(json_path, {"family": res})
    raise typer.Exit(0 if is_positive(res.family_verdict) else 1)
