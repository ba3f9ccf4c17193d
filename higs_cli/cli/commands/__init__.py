"""One module per CLI command; each exposes ``register(app)``.

Command modules import only typer at top level; everything heavy is imported inside the
command function, so `higs --help` stays fast.
"""

from __future__ import annotations

import importlib

import typer

COMMANDS = ("certify", "design", "fit", "simulate", "df", "freq", "batch", "bench", "examples", "codegen")


def register_all(app: typer.Typer) -> None:
    for name in COMMANDS:
        try:
            mod = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"{__name__}.{name}":
                continue  # command not built yet
            raise
        mod.register(app)
