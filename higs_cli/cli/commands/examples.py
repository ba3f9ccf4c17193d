"""`higs examples`: the bundled plants and controllers, by name, from any folder."""

from __future__ import annotations

from typing import Optional

import typer

from higs_cli.cli.commands.common import LENIENT_CONTEXT, fail, one_line_errors, reject_extra_args, stdout_console

HELP = """List, locate or copy the bundled example files (they ship inside the package).

ACTION is one of:
  list        the bundled plants and controllers (a bare NAME works wherever a file is expected:
              `higs certify mems_2dof`, `--controller mems_2dof_paper`; an existing file wins)
  path [WHAT] print the folder of the bundled plants (WHAT = plants, default) or controllers (configs)
  copy DIR    copy plants/ and configs/ into DIR (refuses to overwrite existing files)

Exit codes: 0 done; 2 bad usage or a file that exists already."""


def register(app: typer.Typer) -> None:
    @app.command("examples", help=HELP, context_settings=LENIENT_CONTEXT)
    @one_line_errors
    def examples_cmd(
        ctx: typer.Context,
        action: str = typer.Argument("list", metavar="ACTION", help="list | path | copy"),
        target: Optional[str] = typer.Argument(None, metavar="[WHAT|DIR]", show_default=False),
    ) -> None:
        reject_extra_args(ctx, "examples")
        from higs_cli import data

        con = stdout_console()
        if action == "list":
            if target is not None:
                fail("command line: examples list takes no further argument", 2)
            con.print("plants:      " + " ".join(data.names("plant")))
            con.print("controllers: " + " ".join(data.names("controller")))
        elif action == "path":
            folders = {"plants": data.plants_dir(), "configs": data.configs_dir()}
            if (target or "plants") not in folders:
                fail(f"command line: examples path: expected plants or configs, got {target!r}", 2)
            typer.echo(str(folders[target or "plants"]))
        elif action == "copy":
            if not target:
                fail("command line: examples copy: expected a destination folder DIR", 2)
            _copy(target)
            from higs_cli.cli.markup import markup_text

            con.print(f"copied the bundled plants/ and configs/ into {markup_text(target)}")
        else:
            fail(f"command line: ACTION: expected list, path or copy, got {action!r}", 2)


def _copy(dest: str) -> None:
    import shutil
    from pathlib import Path

    from higs_cli import data

    root = Path(dest)
    pairs = []
    for src_dir, name in ((data.plants_dir(), "plants"), (data.configs_dir(), "configs")):
        for src in sorted(p for p in src_dir.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
            pairs.append((src, root / name / src.relative_to(src_dir)))
    clash = [str(d) for _, d in pairs if d.exists()]
    if clash:
        fail(f"{clash[0]}: exists already; examples copy overwrites nothing (choose an empty DIR)", 2)
    if root.exists() and not root.is_dir():
        fail(f"{root}: expected a folder, it is a file", 2)
    for src, dst in pairs:
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, dst)
