"""The `higs` command line (typer): the app in :mod:`higs_cli.cli.app`, one module per command in
:mod:`higs_cli.cli.commands`."""

from higs_cli.cli.app import app, main

__all__ = ["app", "main"]
