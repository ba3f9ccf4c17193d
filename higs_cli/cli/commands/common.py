"""Shell helpers shared by the commands: one-line errors, exit codes, rich console."""

from __future__ import annotations

import functools
import sys
from typing import Any, Callable

import typer

from higs_cli.errors import ArgumentError, HigsError

# Core argument names (as ArgumentError spells them) whose option is spelled differently; the
# first option the running command has wins. Anything else maps to the option of the command
# parameter with the same name (omega_h -> --omega-h).
ARGUMENT_OPTIONS: dict[str, tuple[str, ...]] = {
    "max_dc_gain_increase": ("--max-dc-gain-increase",),
    "refine_rounds": ("--refine",),
    "start_s": ("--start",),
    "scenario.duration_s": ("--duration",),
    "scenario.frequency_hz": ("--pulse-hz", "--frequency-hz"),
    "scenario.f1_hz": ("--f1-hz",),
    "scenario.amplitude": ("--amplitude",),
    "scenario.x0": ("--x0",),
    "results_path": ("--results",),
}


# How the running command prints its human output: `--json -` sends the JSON to stdout and the
# tables to stderr; `-q` silences the tables. Reset at the start of every invocation (app.py).
_MODE = {"json_stdout": False, "quiet": False}


def output_mode(json_path: Any = None, quiet: bool = False) -> None:
    """Set where this command's human output goes (call first in a command with --json / -q)."""
    _MODE["json_stdout"] = json_path is not None and str(json_path) == "-"
    _MODE["quiet"] = bool(quiet)


def reset_output_mode() -> None:
    output_mode(None, False)


def stderr_console():
    from rich.console import Console

    con = Console(stderr=True, highlight=False, emoji=False, quiet=_MODE["quiet"])  # ":smile:" in a name stays text
    if not con.is_terminal:  # a log file: one message, one line
        con.soft_wrap = True
    return con


def stdout_console():
    """The console for tables and results: stdout, or stderr when the JSON goes to stdout."""
    from rich.console import Console

    con = Console(stderr=_MODE["json_stdout"], highlight=False, emoji=False, quiet=_MODE["quiet"])
    if not con.is_terminal:  # a pipe or a CI log: never wrap a result line at 80 columns
        con.soft_wrap = True
    return con


def emit_json(path: Any, obj: Any) -> None:
    """Write the JSON of ``obj`` to ``path`` atomically, or to stdout when ``path`` is ``-``."""
    if str(path) == "-":
        import json

        from higs_cli.io.serialize import to_jsonable

        sys.stdout.write(json.dumps(to_jsonable(obj), indent=2, allow_nan=False) + "\n")
        sys.stdout.flush()
        return
    from higs_cli.io.atomic import write_json

    write_json(path, obj)


def print_table(table: Any, console: Any = None) -> None:
    """Print a rich table without losing digits (folded on a terminal, plain text when piped)."""
    from higs_cli.cli.tables import print_table as _print

    _print(console or stdout_console(), table)


def fail(message: str, code: int) -> None:
    """Print one line to stderr and exit with ``code``."""
    from higs_cli.errors import one_line

    sys.stderr.write(f"higs: {one_line(message)}\n")
    raise typer.Exit(code)


# Commands accept unknown options themselves so that a typo gets our one-line error (exit 2)
# instead of click's multi-line usage block: pair this with :func:`reject_extra_args`.
LENIENT_CONTEXT = {"allow_extra_args": True, "ignore_unknown_options": True}


def reject_extra_args(ctx: typer.Context, command: str) -> None:
    """Exit 2 with one line if the command line held anything the command did not declare."""
    if ctx.args:
        from higs_cli.cli.errors import command_option_names, suggest

        word = ctx.args[0]
        hint = suggest(word.split("=")[0], command_option_names(ctx.command)) if word.startswith("-") else ""
        kind = "unknown option" if word.startswith("-") else "unexpected argument"
        fail(f"command line: {kind} {word} for higs {command}{hint or f' (see higs {command} --help)'}", 2)


def command_options(fn: Callable[..., Any]) -> dict[str, str]:
    """``{parameter name: its long option}`` of a typer command function (from its defaults)."""
    import inspect

    out = {}
    for name, p in inspect.signature(fn).parameters.items():
        decls = [d for d in getattr(p.default, "param_decls", None) or () if d.startswith("--")]
        if decls and isinstance(p.default, typer.models.OptionInfo):
            out[name] = max(decls, key=len)
    return out


def option_for(argument: str, options: dict[str, str]) -> str | None:
    """The option (of a command with ``options``) that sets core argument ``argument``, if any."""
    for opt in ARGUMENT_OPTIONS.get(argument, ()):
        if opt in options.values():
            return opt
    return options.get(argument)


def error_message(exc: HigsError, options: dict[str, str] | None = None) -> str:
    """The one-line CLI form of a core error: an argument becomes the option the user typed."""
    if isinstance(exc, ArgumentError):
        opt = option_for(exc.argument, options or {})
        if opt is not None:
            return f"command line: {opt}: {exc.expected}"
    return str(exc)


def one_line_errors(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Turn HigsError (and only it) into a one-line message with its exit code."""

    options = command_options(fn)

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except HigsError as exc:
            fail(error_message(exc, options), exc.exit_code)
        except OSError as exc:  # an output (or input) the OS refused: one line, exit 2 (issue 10)
            fail(f"{exc.filename + ': ' if isinstance(exc.filename, str) else ''}{exc.strerror or exc}", 2)

    return wrapper
