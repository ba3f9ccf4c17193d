"""`higs batch`: certify / design / simulate a whole plant library, locally or on Dask."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from higs_cli.cli.commands.common import emit_json, fail, one_line_errors, output_mode, stderr_console, stdout_console
from higs_cli.cli.markup import markup_text as esc  # names and texts from files: rich markup and control characters

HELP = """Run steps on every plant file in PATH... (files, folders, globs) and check expectations.

A folder contributes its *.yaml / *.yml files (sub-folders only with --recursive). Each plant runs
the chosen steps (default: certify) in its own worker; a bad file, a failing step or a timeout
becomes an error row and the others go on. Every finished plant is appended at once to the
results file (JSON lines), so an interrupted run loses nothing; --resume skips plants already done
(same file content, same steps; error rows are retried). A plant file's `expect: {verdict: ...}`
block turns the run into a regression test. Steps: load (validate only),
certify, design (default options; skipped when certify finds the plant not NI), simulate (the
designed controller on the design's scenario and sampling, open vs closed loop).

Exit codes: 0 every plant passed its steps and matched its expectation (without an expectation,
certify must find the plant NI or strictly NI); 1 some plant failed, mismatched or errored;
2 usage error (no PATH matches, bad --steps, bad option)."""


def register(app: typer.Typer) -> None:
    @app.command("batch", help=HELP)
    @one_line_errors
    def batch_cmd(
        paths: List[str] = typer.Argument(..., metavar="PATH", help="Plant files, folders or globs.", show_default=False),
        steps: str = typer.Option("certify", "--steps", metavar="STEPS", help="Comma list of steps: load, certify, design, simulate."),
        jobs: int = typer.Option(1, "--jobs", "-j", min=0,
                                 help="Local worker processes (0: run in this process, no timeout)."),
        scheduler: Optional[str] = typer.Option(None, "--scheduler", metavar="ADDRESS",
                                                help="Dask scheduler address, e.g. tcp://host:8786."),
        json_path: Optional[Path] = typer.Option(None, "--json", metavar="PATH",
                                                 help="Write the results, one entry per plant ('-': stdout)."),
        junit_path: Optional[Path] = typer.Option(None, "--junit", metavar="PATH", help="Write JUnit XML (one testcase per plant and step)."),
        results: Optional[Path] = typer.Option(None, "--results", metavar="PATH",
                                               help="JSON-lines results file [default: <json>l, else .higs-batch/run-<id>.jsonl, one per plants+steps]."),
        resume: bool = typer.Option(False, "--resume", help="Skip plants already done in the results file."),
        timeout: Optional[float] = typer.Option(None, "--timeout-per-plant", min=0.0,
                                                help="Seconds per plant; a plant that takes longer becomes an error row."),
        recursive: bool = typer.Option(False, "--recursive", "-r", help="Also search sub-folders of folder PATHs."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar and no table."),
    ) -> None:
        from higs_cli.batch.core import BatchOptions, NoPlants, discover
        from higs_cli.batch.results import default_results_path
        from higs_cli.batch.steps import parse_steps

        try:
            step_names = parse_steps(steps)
        except ValueError as exc:
            fail(f"command line: --steps: {exc}", 2)
        if scheduler is not None and jobs == 0:
            fail("command line: --jobs 0 (in-process) and --scheduler exclude each other", 2)
        if scheduler is not None and not _have_dask():
            fail("command line: --scheduler: needs Dask, an optional extra: pip install 'higs[dask]'", 2)
        if timeout is not None and jobs == 0:
            fail("command line: --timeout-per-plant needs worker processes (--jobs 1 or more)", 2)
        if timeout is not None and not 0 < timeout < 1e9:
            fail("command line: --timeout-per-plant: expected a finite number of seconds > 0 (omit it for no timeout)", 2)
        try:
            files = discover(paths, recursive=recursive)
        except NoPlants as exc:
            fail(str(exc), 2)
        output_mode(json_path, quiet)
        if json_path is not None and str(json_path) == "-":
            json_path_out, json_path = json_path, None  # stdout: no results file named after it
        else:
            json_path_out = json_path
        from higs_cli.io.safe_paths import check_output

        for out_path, role in ((json_path, "--json file"), (junit_path, "--junit file")):
            check_output(out_path, files, what=role)  # before a results name is derived from it
        if results is None:
            results = json_path.with_name(json_path.name + "l") if json_path and json_path.suffix == ".json" \
                else (json_path.with_name(json_path.name + ".jsonl") if json_path else Path(default_results_path(files, step_names)))
        opts = BatchOptions(steps=step_names, jobs=max(jobs, 1), scheduler=scheduler, timeout_s=timeout,
                            resume=resume, results_path=str(results), in_process=jobs == 0)
        for out_path, role in ((json_path, "--json file"), (junit_path, "--junit file")):
            check_output(out_path, [*files, results], what=role)
        result = _run_with_progress(files, opts, quiet)
        from higs_cli.io.atomic import write_text

        if json_path_out is not None:
            emit_json(json_path_out, result.to_dict())
        if junit_path is not None:
            from higs_cli.report.junit import junit_xml

            write_text(junit_path, junit_xml(result))
        if not quiet:
            _render_summary(result, results)
        raise typer.Exit(0 if result.ok else 1)


def _run_with_progress(files, opts, quiet):
    from higs_cli.batch.core import run_batch

    if quiet:
        return run_batch(files, opts)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("[bold]batch"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TextColumn("{task.description}"), console=stderr_console(), transient=True) as bar:
        tid = bar.add_task("", total=len(files))

        def tick(rec):
            bar.update(tid, advance=1, description=f"{esc(rec.get('name') or rec['plant_file'])}: {esc(rec['status'])}")

        return run_batch(files, opts, progress=tick)


def _render_summary(result, results_path) -> None:
    from rich.table import Table

    from higs_cli.batch.core import summary_rows

    con = stdout_console()
    wide = con.width >= 120 or not con.is_terminal  # piped: plain text, every column (nothing is cut)
    colour = {"pass": "green", "fail": "red", "error": "magenta"}
    table = Table(title=f"higs batch: {', '.join(result.steps)} ({result.executor})")
    for col in ("plant", "verdict", "status", "s"):
        table.add_column(col, no_wrap=True, justify="right" if col == "s" else "left")
    if wide:
        table.add_column("key numbers", overflow="fold")
    rows = summary_rows(result)
    for row in rows:
        st = row["status"].replace(" (resumed)", " (r)")
        verdict = row["verdict"]
        if row["expected"] not in ("-", row["verdict"]):
            verdict += f" (expected {row['expected']})"
        cells = [esc(row["plant"]), esc(verdict), f"[{colour.get(st.split()[0], 'white')}]{esc(st)}[/]", f"{row['seconds']:.2f}"]
        table.add_row(*cells, *([esc(row["numbers"])] if wide else []))
    from higs_cli.cli.tables import print_table

    print_table(con, table)
    for row in rows:
        if row["message"] and not row["status"].startswith("pass"):
            con.print(f"[bold]{esc(row['plant'])}[/]: {esc(row['message'])}", soft_wrap=True)
        elif row.get("skipped"):  # a step that does not apply (not NI, pole at s = 0): say why
            con.print(f"[dim]{esc(row['plant'])}: {esc(row['skipped'])}[/]", soft_wrap=True)
    c = result.counts
    from higs_cli.numbers import plural

    con.print(f"{plural(len(result.records), 'plant')}: {c['pass']} passed, {c['fail']} failed, "
              f"{plural(c['error'], 'error')}"
              f" ({result.resumed} resumed, marked (r)) in {result.seconds:.1f} s; results in {esc(results_path)}",
              soft_wrap=True)


def _have_dask() -> bool:
    import importlib.util

    try:
        return importlib.util.find_spec("distributed") is not None and importlib.util.find_spec("dask") is not None
    except ImportError:
        return False
