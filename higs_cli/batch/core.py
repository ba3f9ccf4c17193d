"""`higs batch`: run steps (certify, design, simulate) over a library of plant files.

This module is the batch's orchestration layer, so unlike the numerical core it touches files:
:func:`discover` and :func:`file_hash` read the file system, :func:`run_batch` appends one JSON
line per finished plant to the results file (flush + fsync, so a killed run keeps every finished
plant) and dispatches the work to local worker processes or a Dask scheduler
(:mod:`higs_cli.batch.pool`). Resume decisions (:func:`reusable`) and summaries are pure. Per-plant
work is :func:`higs_cli.batch.worker.run_plant` with the step registry :mod:`higs_cli.batch.steps`;
the final ``--json`` / ``--junit`` files are written by the shell through :mod:`higs_cli.io.atomic`.

Discovery
---------
A PATH that exists and is not a folder is taken as it is (any extension, FIFOs and devices too:
a bad file becomes an error row in its worker; :mod:`higs_cli.batch.discover`). A folder
contributes its ``*.yaml`` and ``*.yml`` files (not its sub-folders, unless ``recursive``). Any other
PATH is a glob (``**`` allowed). Duplicates are dropped, order is kept. A PATH that matches nothing
is a usage error.

Resume
------
A plant is skipped when the results file already holds a ``pass`` or ``fail`` record for the same
absolute path, the same steps and the same content hash (sha256 of the plant file and its FRD data
file). Error rows (bad file, timeout, crash) are retried. The parent parses no plant file: the
worker records the hashes, the parent compares bytes (:mod:`higs_cli.batch.results`). The results
file is locked for the whole run; a second batch on it is refused with one line.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from higs_cli.batch.results import STATUS_ERROR, STATUS_FAIL, STATUS_PASS
from higs_cli.batch.worker import Task

HOOK_ENV = "HIGS_BATCH_TEST_HOOK"
DEFAULT_RESULTS = ".higs-batch.jsonl"


from higs_cli.batch.discover import NoPlants, discover  # noqa: E402,F401 - public names of this module
from higs_cli.batch.results import (  # noqa: E402,F401
    ResultsBusy,
    ResultsLog,
    file_hash,
    plant_digest,
    read_results,
    resumable,
    reusable,
    still_valid,
)


# ---------------------------------------------------------------- the run
@dataclass(frozen=True)
class BatchOptions:
    steps: tuple[str, ...] = ("certify",)
    jobs: int = 1
    scheduler: Any = None              # Dask address or Client; None = local processes
    timeout_s: float | None = None
    resume: bool = False
    results_path: str = DEFAULT_RESULTS
    in_process: bool = False           # run in this process, one by one (tests, debugging)
    step_funcs: dict[str, Callable] | None = field(default=None, compare=False)


@dataclass(frozen=True)
class BatchResult:
    records: tuple[dict[str, Any], ...]   # one per plant, in discovery order
    steps: tuple[str, ...]
    seconds: float
    resumed: int                          # plants taken from the results file
    executor: str

    @property
    def counts(self) -> dict[str, int]:
        c = {STATUS_PASS: 0, STATUS_FAIL: 0, STATUS_ERROR: 0}
        for r in self.records:
            c[r["status"]] = c.get(r["status"], 0) + 1
        return c

    @property
    def ok(self) -> bool:
        return all(r["status"] == STATUS_PASS for r in self.records)

    def to_dict(self) -> dict[str, Any]:
        return {"steps": list(self.steps), "seconds": self.seconds, "resumed": self.resumed,
                "executor": self.executor, "counts": self.counts, "ok": self.ok,
                "plants": [public_record(r) for r in self.records]}


def public_record(rec: dict[str, Any]) -> dict[str, Any]:
    """The ``--json`` entry of a plant (the JSON line minus bookkeeping)."""
    keep = ("plant_file", "name", "verdict", "expected_verdict", "status", "error", "steps",
            "numbers", "seconds", "hash", "resumed", "host", "warnings", "notes")
    return {k: rec.get(k) for k in keep}


def hook_from_env() -> dict[str, Any]:
    """The test-only hook from ``HIGS_BATCH_TEST_HOOK`` (see :mod:`higs_cli.batch.worker`)."""
    raw = os.environ.get(HOOK_ENV)
    if not raw:
        return {}
    try:
        hook = json.loads(raw)
    except json.JSONDecodeError:
        return {}
    return hook if isinstance(hook, dict) else {}


def make_tasks(files: Sequence[str], opts: BatchOptions) -> list[Task]:
    """One task per file. For Dask the file contents travel with the task, so workers on other
    machines need no shared file system (a worker that sees the file uses it directly)."""
    from higs_cli.batch.worker import payload_of

    hook = hook_from_env()
    out = []
    for i, f in enumerate(files):
        payload = None
        if opts.scheduler is not None:
            try:
                payload = payload_of(f)
            except OSError:
                payload = None  # unreadable: the worker reports it as an error row
        # no hashing or parsing here: the worker hashes the files inside the per-plant timeout
        out.append(Task(index=i, plant_file=f, plant_path=str(Path(f).resolve()), file_hash="",
                        steps=tuple(opts.steps), hook=hook, step_funcs=opts.step_funcs, payload=payload))
    return out


def run_batch(files: Sequence[str], opts: BatchOptions,
              progress: Callable[[dict[str, Any]], None] | None = None) -> BatchResult:
    """Run ``opts.steps`` on every plant file; append each record to ``opts.results_path``.

    ``progress(record)`` is called once per plant (resumed plants first), in completion order.
    The results file is locked for the whole run (:class:`ResultsBusy` if another batch holds it)
    and may not be one of ``files``.
    """
    from higs_cli.io.safe_paths import check_output

    t0 = time.perf_counter()
    if isinstance(opts.scheduler, str):  # a malformed address fails before any file is touched
        from higs_cli.batch.pool import check_address

        check_address(opts.scheduler)
    check_output(opts.results_path, files, what="the results file")
    _regular_or_absent(opts.results_path)
    try:  # lock first: a second batch on the same file is refused before it reads anything
        log = ResultsLog(opts.results_path, truncate=not opts.resume)
    except OSError as exc:
        from higs_cli.errors import ArgumentError

        raise ArgumentError("results_path", f"cannot write {opts.results_path}: "
                         f"{exc.strerror or exc}") from None
    try:
        return _run_locked(files, opts, progress, log, t0)
    finally:
        log.close()


def _regular_or_absent(path: str) -> None:
    import stat

    from higs_cli.errors import InputError
    from higs_cli.io.safe_paths import kind_of

    try:
        mode = os.stat(path).st_mode
    except OSError:
        return
    if not stat.S_ISREG(mode):
        raise InputError(path, "", f"the results file must be a regular file, got {kind_of(mode)}")


def _run_locked(files: Sequence[str], opts: BatchOptions, progress: Callable[[dict[str, Any]], None] | None,
                log: ResultsLog, t0: float) -> BatchResult:
    from higs_cli.batch.pool import run_dask, run_inprocess, run_local

    tasks = make_tasks(files, opts)
    done = resumable(read_results(opts.results_path), opts.steps) if opts.resume else {}
    records: dict[int, dict[str, Any]] = {}
    todo = []
    for t in tasks:
        old = done.get((t.plant_path, plant_digest(t.plant_path))) if done else None
        if old is not None and still_valid(old, t.plant_path):
            rec = dict(old, index=t.index, plant_file=t.plant_file, resumed=True)
            records[t.index] = rec
            if progress:
                progress(rec)
        else:
            todo.append(t)
    if opts.scheduler is not None or (opts.jobs > 1 and not opts.in_process):
        # biggest files first: the slowest plants start early, so parallel runs end sooner
        todo.sort(key=lambda t: -_size(t.plant_path))

    def finished(rec: dict[str, Any]) -> None:
        rec["resumed"] = False
        rec["finished_at"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        log.append(rec)
        records[rec["index"]] = rec
        if progress:
            progress(rec)

    if opts.scheduler is not None:
        executor = "dask"
        run_dask(todo, opts.scheduler, opts.timeout_s, finished)
    elif opts.in_process:
        executor = "in-process"
        run_inprocess(todo, finished)
    else:
        executor = f"local x{opts.jobs}"
        run_local(todo, max(1, opts.jobs), opts.timeout_s, finished)
    ordered = tuple(records[t.index] for t in tasks if t.index in records)
    return BatchResult(records=ordered, steps=tuple(opts.steps), seconds=time.perf_counter() - t0,
                       resumed=len(tasks) - len(todo), executor=executor)


def _size(path: str) -> int:
    try:
        return os.path.getsize(path)
    except OSError:
        return 0


def summary_rows(result: BatchResult) -> list[dict[str, Any]]:
    """One short row per plant for the summary table (plain data; the shell renders it)."""
    rows = []
    for r in result.records:
        nums = r.get("numbers") or {}
        key = []
        for k in ("certify.k_h_equal_max", "design.k_h", "design.omega_h", "design.lmi_margin",
                  "simulate.settling_time_closed_s"):
            if nums.get(k) is not None:
                key.append(f"{k.split('.', 1)[1]}={_short(nums[k])}")
        bad = [f"{n}: {e.get('message')}" for n, e in (r.get("steps") or {}).items()
               if e.get("status") in ("failed", "error")]
        rows.append({"plant": r.get("name") or Path(r["plant_file"]).stem, "file": r["plant_file"],
                     "verdict": r.get("verdict") or "-", "expected": r.get("expected_verdict") or "-",
                     "status": r["status"] + (" (resumed)" if r.get("resumed") else ""),
                     "numbers": ", ".join(key), "seconds": r.get("seconds") or 0.0,
                     "message": r.get("error") or ("; ".join(bad) if bad else ""),
                     # why a step did not apply (the simulate step that follows a skipped design says nothing new)
                     "skipped": "; ".join(f"{n} skipped: {e.get('message')}" for n, e in (r.get("steps") or {}).items()
                                          if e.get("status") == "skipped"
                                          and "design was skipped" not in str(e.get("message")))})
    return rows


def _short(v: Any) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(_short(x) for x in v) + "]"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)
