"""One error style for the whole command line: one line on stderr, exit 2, "did you mean".

click reports usage errors with a multi-line usage block and no suggestion for a mistyped
command; :class:`higs_cli.cli.app.OneLineGroup` catches every click error at the top and prints
:func:`usage_line` instead.
"""

from __future__ import annotations

import difflib
from typing import Any, Iterable

# typer vendors its own click (typer._click): its exceptions are not the `click` package's
from typer._click.exceptions import ClickException, MissingParameter, NoSuchOption
from typer.core import TyperArgument, TyperGroup, TyperOption


def suggest(word: str, choices: Iterable[str]) -> str:
    """`` (did you mean X?)`` for the closest of ``choices``, or an empty string."""
    close = difflib.get_close_matches(word, sorted(set(choices)), n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


def command_option_names(command: Any) -> list[str]:
    """Every visible option spelling of ``command`` (``--controller``, ``-q``, ...)."""
    if command is None:
        return []
    out = []
    for p in command.params:
        if isinstance(p, TyperOption) and not p.hidden:
            out += list(p.opts) + list(p.secondary_opts)
    return out


def usage_line(exc: ClickException) -> str:
    """The one-line form of a click error."""
    ctx = getattr(exc, "ctx", None)
    where = ctx.command_path if ctx is not None else "higs"
    see = f" (see {where} --help)"
    if isinstance(exc, NoSuchOption):
        hint = suggest(exc.option_name, command_option_names(ctx.command if ctx else None))
        return f"command line: unknown option {exc.option_name} for {where}{hint or see}"
    if isinstance(exc, MissingParameter) and exc.param is not None:
        p = exc.param
        name = (getattr(p, "metavar", None) or p.name.upper()) if isinstance(p, TyperArgument) else p.opts[-1]
        return f"command line: missing {name}{see}"
    msg = exc.format_message().strip().rstrip(".")
    if msg.startswith("No such command") and ctx is not None and isinstance(ctx.command, TyperGroup):
        name = msg.split("'")[1] if msg.count("'") >= 2 else msg.split(" ", 3)[-1]
        hint = suggest(name, ctx.command.list_commands(ctx))
        return f"command line: no command {name!r}{hint or ' (see higs --help)'}"
    return f"command line: {msg}{see}"

