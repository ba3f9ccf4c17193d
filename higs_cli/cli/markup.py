"""Names and texts from files on the console: control characters and rich markup escaped."""

from __future__ import annotations

from higs_cli.io.names import terminal_text


def markup_text(text: object) -> str:
    """:func:`~higs_cli.io.names.terminal_text` with rich console markup (``[bold]``) escaped as well.

    The one function every name or text from a file (plant, channel, controller, FRD source,
    plant file path, message) passes through before it reaches a rich table or console line; the
    consoles run with ``emoji=False``, so ``:smile:`` stays text as well.
    """
    from rich.markup import escape

    return escape(terminal_text(text))
