"""One plant of a batch: load it, run the steps, return one JSON-ready record. Never raises.

This is the function every executor (local worker processes, Dask workers) calls, so the same
plant gives the same record everywhere (apart from timings and the host).

Test hook (tests only): ``Task.hook`` may carry ``{"sleep": {stem: seconds}, "exit": [stem]}``;
the batch driver fills it from the ``HIGS_BATCH_TEST_HOOK`` environment variable (JSON). A plant
whose file stem is listed sleeps before its steps (to make a run slow or hang) or makes its worker
process exit abruptly (to test worker deaths). Nothing else reads the variable.
"""

from __future__ import annotations

import json
import os
import platform
import re
import socket
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from higs_cli.batch.results import STATUS_ERROR, STATUS_FAIL, STATUS_PASS


@dataclass(frozen=True)
class Task:
    """What a worker needs to process one plant (picklable, small)."""

    index: int
    plant_file: str                      # as discovered (shown in reports)
    plant_path: str                      # absolute path (the resume key)
    file_hash: str
    steps: tuple[str, ...]
    hook: dict[str, Any] = field(default_factory=dict)
    step_funcs: dict[str, Callable] | None = None   # in-process stand-ins (tests, Dask); else registry
    payload: dict[str, bytes] | None = None         # file contents for remote workers (see run_plant)


def base_record(task: Task) -> dict[str, Any]:
    return {"index": task.index, "plant_file": task.plant_file, "plant_path": task.plant_path,
            "hash": task.file_hash, "steps_requested": list(task.steps), "name": None,
            "verdict": None, "expected_verdict": None, "status": STATUS_ERROR, "error": None,
            "steps": {}, "numbers": {}, "seconds": 0.0, "load_seconds": 0.0}


def error_record(task: Task, message: str, seconds: float = 0.0) -> dict[str, Any]:
    """The row for a plant that never produced a result (timeout, dead worker)."""
    rec = base_record(task)
    rec["error"] = message
    rec["seconds"] = seconds
    rec["host"] = socket.gethostname()
    return rec


def _apply_hook(task: Task) -> None:
    stem = Path(task.plant_file).stem
    delay = (task.hook.get("sleep") or {}).get(stem)
    if delay:
        time.sleep(float(delay))
    if stem in (task.hook.get("exit") or ()):
        os._exit(3)


def _exc_message(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text if type(exc).__module__.startswith("higs") else f"{type(exc).__name__}: {text}"


def run_plant(task: Task, progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Load the plant and run ``task.steps`` in order; the record says what happened.

    ``progress(stage)`` is called as each stage starts (``load``, then each step's name): the
    local executor reports the stage a timed-out plant was in.

    Python warnings raised meanwhile go into the record (``warnings``, deduplicated) instead of
    the terminal, where they would interleave with other plants' output (main thread only).
    """
    import threading
    import warnings

    if task.payload and not Path(task.plant_path).is_file():
        return _run_shipped(task)
    if threading.current_thread() is not threading.main_thread():
        rec = _run_plant(task, task.plant_path, progress)  # catch_warnings is not thread-safe (Dask threads)
        rec["warnings"] = []
        return rec
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rec = _run_plant(task, task.plant_path, progress)
    seen: list[str] = []
    for w in caught:
        text = f"{w.category.__name__}: {w.message}"
        if text not in seen:
            seen.append(text)
    rec["warnings"] = seen[:20]
    return rec


# A data file a plant file can name (frd.file, state_space.file): a quoted or plain YAML scalar that
# ends in .csv/.npz/.mat. Found in the raw bytes, so the batch parent never parses a plant file.
_SUFFIX = rb"\.(?:csv|npz|mat)"
_DATA_NAME = re.compile(rb'"([^"\n]{0,1024}?' + _SUFFIX + rb')"' + rb"|'([^'\n]{0,1024}?" + _SUFFIX + rb")'"
                        + rb"""|(?<![^\s{\[,])([^\s"'{}\[\],#]{0,1024}?""" + _SUFFIX + rb")(?=[\s,}\]#]|$)",
                        re.IGNORECASE)
MAX_SHIPPED_FILES = 8  # data files shipped per plant, besides the plant file


def data_names_in(text: bytes) -> list[str]:
    """Relative file names ending in .csv/.npz/.mat that a plant file's text mentions, in order, unique.

    A plain text scan, not a YAML parse (the batch parent calls it before any per-plant timeout):
    it may find a name the plant does not use (a comment), never a path outside the plant's folder
    (absolute names and ``..`` are left out; the worker then reports the file as missing).
    """
    out: list[str] = []
    lines, seen = [], set()
    for hit in re.finditer(_SUFFIX, text, re.IGNORECASE):  # fast: only lines that mention a suffix
        lo, hi = text.rfind(b"\n", 0, hit.start()) + 1, text.find(b"\n", hit.end())
        if lo not in seen:
            seen.add(lo)
            lines.append(text[lo:hi if hi >= 0 else len(text)])
    for m in (m for line in lines for m in _DATA_NAME.finditer(line)):
        name = os.fsdecode(next(g for g in m.groups() if g is not None)).strip()
        parts = Path(name).parts
        if name and not Path(name).is_absolute() and ".." not in parts and "\0" not in name and name not in out:
            out.append(name)
    return out[:MAX_SHIPPED_FILES]


def payload_of(path: str | os.PathLike) -> dict[str, bytes]:
    """The plant file and the data files its text names, keyed by path relative to the plant's
    folder, so a worker without the library on disk can rebuild it (Dask on other machines).

    Reads bytes only (regular files, size-limited: a FIFO or /dev/zero is never read) and parses
    nothing: which data file the plant really uses is resolved by the worker, inside the per-plant
    timeout (:func:`run_plant`). A mentioned file that does not exist or cannot be read is left out.
    """
    from higs_cli.batch.results import MAX_DATA_BYTES, MAX_PLANT_BYTES
    from higs_cli.errors import InputError
    from higs_cli.io.safe_paths import read_input_bytes

    p = Path(path)
    try:
        text = read_input_bytes(p, str(p), "", max_bytes=MAX_PLANT_BYTES)
    except InputError as exc:
        raise OSError(str(exc)) from None
    out, budget = {p.name: text}, MAX_DATA_BYTES  # all shipped data files together
    for name in data_names_in(text):
        try:
            if not (p.parent / name).is_file() or (p.parent / name).stat().st_size > budget:
                continue
            out[name] = read_input_bytes(p.parent / name, str(p), "", max_bytes=budget)
        except (OSError, InputError):  # the worker reports the problem if the plant needs the file
            continue
        budget -= len(out[name])
    return out


def _run_shipped(task: Task) -> dict[str, Any]:
    """Rebuild the plant's files in a temporary folder, run there, report the original names."""
    import tempfile

    assert task.payload is not None
    with tempfile.TemporaryDirectory(prefix="higs-batch-") as tmp:
        for rel, data in task.payload.items():
            dest = Path(tmp) / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_bytes(data)
        local = str(Path(tmp) / Path(task.plant_path).name)
        rec = _run_plant(task, local)
    rec["warnings"] = []
    text = json.dumps(rec).replace(local, task.plant_file).replace(tmp, str(Path(task.plant_file).parent))
    return json.loads(text)


def _run_plant(task: Task, path: str, progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    from higs_cli.batch.steps import STEPS, StepSkipped
    from higs_cli.errors import InputError, NegativeResult
    from higs_cli.io.files import load_plant

    t_all = time.perf_counter()
    rec = base_record(task)
    rec["host"] = socket.gethostname()
    rec["python"] = platform.python_version()
    from higs_cli import __version__

    rec["higs_version"] = __version__
    funcs = task.step_funcs or STEPS
    say = progress or (lambda _stage: None)
    try:
        say("load")
        _apply_hook(task)
        _hash_files(rec, path)
        t0 = time.perf_counter()
        plant = load_plant(path)
        rec["load_seconds"] = time.perf_counter() - t0
    except InputError as exc:
        rec["error"] = str(exc)
        rec["seconds"] = time.perf_counter() - t_all
        return rec
    except Exception as exc:  # an unreadable file must not stop the batch
        rec["error"] = f"cannot load plant: {_exc_message(exc)}"
        rec["seconds"] = time.perf_counter() - t_all
        return rec
    rec["name"] = plant.name
    rec["expected_verdict"] = plant.expect.get("verdict")
    rec["notes"] = list(plant.notes)  # what reading the file did to the model (a descriptor E applied)
    context: dict[str, Any] = {"_skipped": set()}
    for name in task.steps:
        say(name)
        t0 = time.perf_counter()
        entry: dict[str, Any] = {"status": "ok", "numbers": {}, "message": None}
        try:
            numbers = dict(funcs[name](plant, context) or {})
            passed = numbers.pop("passed", True)
            entry["numbers"] = numbers
            if not passed:
                entry["status"] = "failed"
                entry["message"] = _failure_message(name, numbers, rec["expected_verdict"])
        except StepSkipped as exc:
            entry["status"] = "skipped"
            entry["message"] = str(exc)
            context["_skipped"].add(name)
        except NegativeResult as exc:
            entry["status"] = "failed"
            entry["message"] = str(exc)
        except InputError as exc:
            entry["status"] = "error"
            entry["message"] = str(exc)
        except Exception as exc:
            entry["status"] = "error"
            entry["message"] = _exc_message(exc)
            entry["traceback"] = traceback.format_exc(limit=8)
        entry["seconds"] = time.perf_counter() - t0
        rec["steps"][name] = entry
        if "verdict" in entry["numbers"]:
            rec["verdict"] = entry["numbers"]["verdict"]
        for key, val in entry["numbers"].items():
            if key != "verdict":
                rec["numbers"][f"{name}.{key}"] = val
    statuses = [e["status"] for e in rec["steps"].values()]
    if "error" in statuses:
        rec["status"] = STATUS_ERROR
        bad = next(n for n, e in rec["steps"].items() if e["status"] == "error")
        rec["error"] = f"{bad}: {rec['steps'][bad]['message']}"
    elif "failed" in statuses:
        rec["status"] = STATUS_FAIL
    else:  # an expectation is only checked by the certify step (if requested)
        rec["status"] = STATUS_PASS
    rec["seconds"] = time.perf_counter() - t_all
    return rec


def _hash_files(rec: dict[str, Any], path: str) -> None:
    """The resume keys, computed here (inside the per-plant timeout), never in the batch parent."""
    from higs_cli.batch.results import frd_name_of, hash_with_frd, plant_digest

    rec["plant_sha256"] = plant_digest(path)
    rec["frd_file"] = frd_name_of(path) if rec["plant_sha256"] else None
    rec["hash"] = hash_with_frd(path, rec["frd_file"]) if rec["plant_sha256"] else ""


def _failure_message(step: str, numbers: dict, expected: str | None) -> str:
    verdict = numbers.get("verdict")
    if step == "certify" and verdict is not None:
        if expected is not None:
            return f"verdict {verdict}, expected {expected}"
        return f"verdict {verdict} (not certified NI; add expect: {{verdict: {verdict}}} if intended)"
    return f"{step} check failed"
