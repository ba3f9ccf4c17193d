"""CLI basics: version, help, exit codes for usage errors, fast start (no heavy imports)."""

from __future__ import annotations

import subprocess
import sys

from typer.testing import CliRunner

from higs_cli import __version__
from higs_cli.cli.app import app

HEAVY = ("cvxpy", "scipy", "matplotlib", "numba", "dask")


def test_version():
    res = CliRunner().invoke(app, ["--version"])
    assert res.exit_code == 0
    assert res.output.strip() == f"higs {__version__}"


def test_help_documents_exit_codes():
    res = CliRunner().invoke(app, ["--help"])
    assert res.exit_code == 0
    assert "Exit codes" in res.output and "2 bad input" in res.output


def test_unknown_command_is_a_usage_error():
    res = CliRunner().invoke(app, ["no-such-command"])
    assert res.exit_code == 2


def test_help_imports_no_heavy_module():
    code = (
        "import sys\n"
        "from higs_cli.cli.app import app\n"
        "try:\n    app(['--help'])\nexcept SystemExit:\n    pass\n"
        f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout


def test_every_command_help_imports_no_heavy_module():
    code = (
        "import sys\n"
        "from higs_cli.cli.app import app\n"
        "names = [c.name for c in app.registered_commands]\n"
        "for n in names:\n"
        "    try:\n        app([n, '--help'])\n    except SystemExit:\n        pass\n"
        f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]", out.stdout
