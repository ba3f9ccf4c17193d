"""The `higs` command line. Thin shell: parse, call one core function, render.

Exit codes: 0 success / certified, 1 negative verdict or failed check, 2 bad input or usage.
Heavy modules (scipy, cvxpy, matplotlib, numba) are imported inside the commands that need them,
so `higs --help` starts fast.
"""

from __future__ import annotations

import sys
from typing import Any

import typer

# typer vendors its own click (typer._click): its exceptions are not the `click` package's
from typer._click.core import Abort
from typer._click.exceptions import ClickException, NoArgsIsHelpError, UsageError
from typer.core import TyperGroup

from higs_cli import __version__
from higs_cli.cli.commands import register_all

EXIT_HELP = """\
Exit codes: 0 success (plant ni / strictly_ni, loop certified, run, fit or design done);
1 negative or undecided result (not_ni, ni_within_precision, undecided, loop not_certified or
certified_on_measured_band, diverged, refused, infeasible, a failing batch plant);
2 bad input or usage (one line names the file, the field and what was expected)."""


class OneLineGroup(TyperGroup):
    """The ``higs`` group: click errors become one line on stderr and exit 2."""

    def main(self, args: Any = None, prog_name: Any = None, complete_var: Any = None,
             standalone_mode: bool = True, **extra: Any) -> Any:
        from higs_cli.cli.commands.common import reset_output_mode
        from higs_cli.cli.errors import usage_line
        from higs_cli.errors import one_line

        reset_output_mode()
        try:
            rv = super().main(args=args, prog_name=prog_name, complete_var=complete_var,
                              standalone_mode=False, **extra)
        except ClickException as exc:
            if not standalone_mode:
                raise
            if isinstance(exc, NoArgsIsHelpError):  # `higs` alone: the help text, as click shows it
                exc.show()
                sys.exit(exc.exit_code)
            sys.stderr.write(f"higs: {one_line(usage_line(exc))}\n")
            sys.exit(2 if isinstance(exc, UsageError) else exc.exit_code)
        except Abort:
            if not standalone_mode:
                raise
            sys.stderr.write("higs: aborted\n")
            sys.exit(1)
        if not standalone_mode:
            return rv
        sys.exit(rv if isinstance(rv, int) else 0)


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
