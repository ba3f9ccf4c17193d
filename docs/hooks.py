"""MkDocs hook: ``<!-- higs-help: CMD -->`` becomes the output of ``higs CMD --help``, and
``<!-- higs-api -->`` the API reference of every name in ``higs_cli.__all__``.

The CLI reference then shows the installed command's own help text (options, defaults, exit codes),
so it cannot drift from the code; the API reference follows the package's own list of public
names, wherever their definitions live. The text is produced in a subprocess with a fixed width and no
colour, so every build gives the same page.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys

_MARK = re.compile(r"<!-- higs-help:(?P<cmd>[a-z ]*)-->")


def _help(cmd: str) -> str:
    # run as the `higs` command (click names the program after argv[0]), from the installed package
    launcher = "import sys; sys.argv[0] = 'higs'; from higs_cli.cli import main; main()"
    args = [sys.executable, "-c", launcher, *cmd.split(), "--help"]
    env = {**os.environ, "COLUMNS": "100", "TERM": "dumb", "NO_COLOR": "1", "PYTHONSAFEPATH": "1"}
    r = subprocess.run(args, capture_output=True, text=True, env=env, timeout=120)
    if r.returncode != 0:
        raise RuntimeError(f"`higs {cmd} --help` failed (exit {r.returncode}): {r.stderr.strip()}")
    return r.stdout.rstrip()


def on_page_markdown(markdown: str, page, config, files) -> str:  # noqa: ARG001 (MkDocs hook signature)
    markdown = _MARK.sub(lambda m: "```text\n" + _help(m["cmd"].strip()) + "\n```", markdown)
    return markdown.replace("<!-- higs-api -->", _api_reference()) if "<!-- higs-api -->" in markdown else markdown


def _api_reference() -> str:
    """One mkdocstrings block per name in ``higs_cli.__all__``, at the place the name is defined."""
    import inspect

    import higs_cli

    blocks = []
    for name in higs_cli.__all__:
        obj = getattr(higs_cli, name)
        path = f"higs_cli.api.{name}" if inspect.ismodule(obj) else f"{obj.__module__}.{obj.__qualname__}"
        blocks.append(f"::: {path}\n")
    return "\n".join(blocks)


_ROLE = re.compile(r":(?:mod|func|class|meth|data|attr|exc|obj):<code>(~?)([\w.]+)</code>")


def on_page_content(html: str, page, config, files) -> str:  # noqa: ARG001 (MkDocs hook signature)
    """Docstrings name objects with Sphinx roles (``:class:`~higs_cli.plant.Plant```); show the name
    as Sphinx would: the full path, or its last part after a ``~``."""
    return _ROLE.sub(lambda m: f"<code>{m[2].rsplit('.', 1)[-1] if m[1] else m[2]}</code>", html)
