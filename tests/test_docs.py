"""The README and the documentation site: what they promise about themselves.

README.md is the front page (at most 250 lines); its two Quick start commands are what CI runs,
character for character (`.ci/run`); everything else lives in the MkDocs site under docs/, whose
navigation names every page and only pages that exist. `mkdocs build --strict` itself runs in CI.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
# Pages this project writes about itself must stand alone: no pointer to the background material
# the project was specified with.
FORBIDDEN = ("THEORY.md", "paper.tex")


def _quick_start_commands() -> list[str]:
    section = README.split("\n## Quick start\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```bash\n(.*?)\n```", section, re.S)


def _nav_pages(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    if isinstance(node, dict):
        return [p for v in node.values() for p in _nav_pages(v)]
    return [p for v in node for p in _nav_pages(v)]


def test_readme_is_a_front_page():
    assert README.count("\n") <= 250, f"README.md has {README.count(chr(10))} lines (at most 250)"


def test_the_two_quick_start_commands_are_what_ci_runs():
    commands = _quick_start_commands()
    assert len(commands) == 2, commands
    assert all("\n" not in c for c in commands), "each Quick start command is one line"
    install, test = commands
    assert install.startswith("python3.11 -m venv .venv") and "pip install . && higs design mems_2dof" in install
    assert test.startswith("python3.11 -m venv .venv") and test.endswith("python -m pytest -q")
    ci_lines = (ROOT / ".ci" / "run").read_text().splitlines()
    for command in commands:
        assert command in ci_lines, f".ci/run does not run, verbatim: {command}"


def test_every_page_is_in_the_site_navigation_and_exists():
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    nav = _nav_pages(config["nav"])
    pages = {p.relative_to(ROOT / "docs").as_posix() for p in (ROOT / "docs").rglob("*.md")}
    assert len(nav) == len(set(nav)), "a page is named twice in the navigation"
    assert set(nav) == pages, {"not in nav": pages - set(nav), "missing": set(nav) - pages}


def test_readme_links_into_the_docs_resolve():
    links = re.findall(r"\]\((docs/[^)#]+)", README)
    assert len(links) >= 15, links
    for link in links:
        assert (ROOT / link).is_file(), link


def test_the_docs_stand_alone():
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        text = path.read_text(encoding="utf-8")
        for word in FORBIDDEN:
            assert word not in text, f"{path.relative_to(ROOT)} cites {word!r}"


def test_the_docs_extra_is_pinned_for_ci():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extra = project["optional-dependencies"]["docs"]
    pinned = {line.split("==")[0].lower().replace("_", "-")
              for line in (ROOT / "constraints" / "ci.txt").read_text().splitlines() if "==" in line}
    for requirement in extra:
        name = re.match(r"[A-Za-z0-9_.-]+", requirement)[0].lower().replace("_", "-")
        assert name in pinned, f"{name} (extra [docs]) is not pinned in constraints/ci.txt"


def test_the_cli_reference_shows_the_help_of_every_command():
    import typer.main

    from higs_cli.cli.app import app

    commands = set(typer.main.get_command(app).commands)
    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    shown = {m.strip() for m in re.findall(r"<!-- higs-help:([a-z ]*)-->", text)}
    assert shown == commands | {""}, {"undocumented": commands - shown, "not a command": shown - commands - {""}}
    for command in commands:
        assert f"## `higs {command}" in text, f"docs/cli.md has no section for higs {command}"
