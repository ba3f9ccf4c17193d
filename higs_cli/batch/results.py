"""The batch results file (JSON lines): locked, appended, fsynced; resume decisions.

One ``higs batch`` at a time owns a results file: :class:`ResultsLog` takes an exclusive
``fcntl`` lock (non-blocking) and opens the file for append, so a second batch on the same file
gets one line (:class:`ResultsBusy`) instead of tearing lines. Every record is flushed and
fsynced before the run goes on, so a killed run keeps every finished plant.

Resume without parsing in the parent: the parent hashes the plant file's bytes only
(:func:`plant_digest`, regular files only, size-limited); the worker records the full content
hash (plant file + FRD data file, :func:`file_hash`) and the FRD file it named. A finished record
is reused when the plant bytes match and the full hash, recomputed from the FRD file the record
names, matches too (same plant bytes name the same FRD file).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any, Iterable, Sequence

from higs_cli.errors import InputError

STATUS_PASS, STATUS_FAIL, STATUS_ERROR = "pass", "fail", "error"  # a record's status
MAX_PLANT_BYTES = 32 * 1024 * 1024  # as read_yaml accepts
MAX_DATA_BYTES = 256 * 1024 * 1024  # as the FRD readers accept


class ResultsBusy(InputError):
    """Another batch holds the results file (exit 2, one line)."""


def _bytes_or_none(path: str | os.PathLike, limit: int) -> bytes | None:
    from higs_cli.io.safe_paths import read_input_bytes

    try:
        return read_input_bytes(path, str(path), "", max_bytes=limit)
    except InputError:
        return None


def plant_digest(path: str | os.PathLike) -> str:
    """sha256 of the plant file's bytes ('' if it is not a readable regular file). No parsing."""
    data = _bytes_or_none(path, MAX_PLANT_BYTES)
    return "" if data is None else hashlib.sha256(data).hexdigest()


def hash_with_frd(path: str | os.PathLike, frd_name: str | None) -> str:
    """sha256 over the plant file and the FRD data file ``frd_name`` (relative to the plant)."""
    data = _bytes_or_none(path, MAX_PLANT_BYTES)
    if data is None:
        return ""
    h = hashlib.sha256(data)
    if isinstance(frd_name, str) and frd_name:
        h.update(b"\0frd\0")
        h.update(_bytes_or_none(Path(path).parent / frd_name, MAX_DATA_BYTES) or b"")
    return h.hexdigest()


def frd_name_of(path: str | os.PathLike) -> str | None:
    """The FRD data file a plant file names (parses the YAML: call it in a worker, not the parent)."""
    data = _bytes_or_none(path, MAX_PLANT_BYTES)
    if data is None:
        return None
    try:
        import yaml

        doc = yaml.safe_load(data)
        frd = doc.get("frd") if isinstance(doc, dict) else None
        name = frd.get("file") if isinstance(frd, dict) else None
        return name if isinstance(name, str) and name else None
    except Exception:  # a broken file still gets a hash; the worker reports the problem
        return None


def file_hash(path: str | os.PathLike) -> str:
    """sha256 over the plant file and, if it names one, its FRD data file ('' if unreadable)."""
    return hash_with_frd(path, frd_name_of(path))


def read_results(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Records in a JSON-lines file; a torn last line (killed mid-write) is ignored."""
    p = Path(path)
    if not p.exists():
        return []
    data = _bytes_or_none(p, 1 << 31)
    if data is None:
        return []
    out = []
    for line in data.decode("utf-8", errors="replace").splitlines():
        line = line.strip()
        if not line:
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(rec, dict) and "plant_path" in rec:
            out.append(rec)
    return out


def reusable(records: Iterable[dict[str, Any]], steps: Sequence[str]) -> dict[tuple[str, str], dict]:
    """Finished records that ``--resume`` may reuse, keyed by (absolute path, hash); latest wins."""
    done: dict[tuple[str, str], dict] = {}
    for rec in records:
        if rec.get("status") in (STATUS_PASS, STATUS_FAIL) and list(rec.get("steps_requested", ())) == list(steps):
            done[(rec["plant_path"], rec.get("hash", ""))] = rec
    return done


def resumable(records: Iterable[dict[str, Any]], steps: Sequence[str]) -> dict[tuple[str, str], dict]:
    """Like :func:`reusable`, keyed by (absolute path, sha256 of the plant bytes); latest wins."""
    done: dict[tuple[str, str], dict] = {}
    for rec in records:
        if rec.get("plant_sha256") and rec.get("status") in (STATUS_PASS, STATUS_FAIL) \
                and list(rec.get("steps_requested", ())) == list(steps):
            done[(rec["plant_path"], rec["plant_sha256"])] = rec
    return done


def still_valid(rec: dict[str, Any], path: str) -> bool:
    """A resumable record still describes the plant: its full hash matches the files now."""
    return bool(rec.get("hash")) and hash_with_frd(path, rec.get("frd_file")) == rec["hash"]


class ResultsLog:
    """Append-only JSON-lines log, exclusively locked: every record is flushed and fsynced."""

    def __init__(self, path: str | os.PathLike, *, truncate: bool):
        import fcntl

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "a+", encoding="utf-8")
        try:
            fcntl.flock(self._fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._fh.close()
            raise ResultsBusy(str(self.path), "", "the results file is in use by another higs batch "
                              "(locked); wait for it or give another results file") from None
        if truncate:
            self._fh.truncate(0)
        elif os.fstat(self._fh.fileno()).st_size:
            # a run killed mid-line leaves a torn line: start ours on a fresh line
            with open(self.path, "rb") as fh:
                fh.seek(-1, os.SEEK_END)
                if fh.read(1) != b"\n":
                    self._fh.write("\n")

    def append(self, rec: dict[str, Any]) -> None:
        from higs_cli.io.serialize import to_jsonable

        self._fh.write(json.dumps(to_jsonable(rec), allow_nan=False, sort_keys=True) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()  # releases the lock


def default_results_path(files: Sequence[str], steps: Sequence[str]) -> str:
    """The results file of a run without ``--results`` / ``--json``: one per (plants, steps).

    ``.higs-batch/run-<digest>.jsonl`` in the working folder, the digest taken over the sorted
    absolute plant paths and the steps: the same run finds its file again (``--resume``), two
    different runs never share one.
    """
    h = hashlib.sha256("\0".join(sorted(str(Path(f).resolve()) for f in files)).encode())
    h.update(("\0steps\0" + ",".join(steps)).encode())
    return str(Path(".higs-batch") / f"run-{h.hexdigest()[:12]}.jsonl")
