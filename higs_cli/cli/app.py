"""The `higs` command line. Thin shell: parse, call one core function, render.

Exit codes: 0 success / certified, 1 negative verdict or failed check, 2 bad input or usage.
Heavy modules (scipy, cvxpy, matplotlib, numba) are imported inside the commands that need them,
so `higs --help` starts fast.
"""

from __future__ import annotations

import sys

import typer

from higs_cli import __version__
from higs_cli.cli.commands import register_all
from higs_cli.cli.errors import OneLineGroup

EXIT_HELP = """\
Exit codes: 0 success (plant ni / strictly_ni, loop certified, run, fit or design done);
1 negative or undecided result (not_ni, ni_within_precision, undecided, loop not_certified or
certified_on_measured_band, diverged, refused, infeasible, a failing batch plant);
2 bad input or usage (one line names the file, the field and what was expected)."""

app = typer.Typer(
    name="higs",
    help="Design and verify hybrid integrator-gain system (HIGS) controllers for "
    "negative-imaginary plants.\n\n" + EXIT_HELP,
    cls=OneLineGroup,
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"higs {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
) -> None:
    """HIGS controllers for negative-imaginary plants."""


register_all(app)


def main() -> None:
    """Console entry point: run the app, map usage errors to exit code 2."""
    try:
        app(standalone_mode=True)  # OneLineGroup prints usage errors as one line and exits with 2
    except KeyboardInterrupt:
        sys.stderr.write("higs: interrupted\n")
        sys.exit(130)


if __name__ == "__main__":
    main()
