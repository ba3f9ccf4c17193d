"""Atomic file writes: an interrupted run never leaves a half-written output."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then rename.

    A FIFO or character device at ``path`` (``/dev/stdout``, ``/dev/null``) is written through,
    never renamed over; a folder or other special file is refused. Every OSError becomes one
    :class:`higs_cli.errors.InputError` (exit 2) naming the file.
    """
    from higs_cli.io.safe_paths import output_error

    path = Path(path)
    try:
        return _write_bytes(path, data)
    except OSError as exc:
        raise output_error(path, exc) from None


def _write_through(path: Path, data: bytes) -> Path:
    # non-blocking open: a FIFO nobody reads fails at once (ENXIO) instead of hanging
    fd = os.open(path, os.O_WRONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    try:
        os.set_blocking(fd, True)
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
    finally:
        os.close(fd)
    return path


def _write_bytes(path: Path, data: Any) -> Path:
    import stat

    from higs_cli.errors import InputError
    from higs_cli.io.safe_paths import kind_of

    if str(path).strip() in ("", "."):
        raise InputError(str(path), "", "expected a file name, got an empty text")
    try:
        st = os.stat(path)
    except FileNotFoundError:
        st = None
    if st is not None and not stat.S_ISREG(st.st_mode):
        if stat.S_ISFIFO(st.st_mode) or stat.S_ISCHR(st.st_mode):
            return _write_through(path, data if isinstance(data, bytes) else b"".join(data))
        raise InputError(str(path), "", f"expected a file name, got {kind_of(st.st_mode)}")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; outputs get the usual permissions
        with os.fdopen(fd, "wb") as fh:
            for chunk in ([data] if isinstance(data, bytes) else data):
                fh.write(chunk)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def write_chunks(path: str | os.PathLike, chunks: Any) -> Path:
    """:func:`write_bytes` for data given as an iterable of byte chunks (streamed to the temporary
    file, so a long output is never held whole in memory)."""
    from higs_cli.io.safe_paths import output_error

    path = Path(path)
    try:
        return _write_bytes(path, chunks)
    except OSError as exc:
        raise output_error(path, exc) from None


def write_text(path: str | os.PathLike, text: str) -> Path:
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Write JSON-ready data (see :func:`higs_cli.io.serialize.to_jsonable`) atomically."""
    from higs_cli.io.serialize import to_jsonable

    return write_text(path, json.dumps(to_jsonable(obj), indent=2, allow_nan=False) + "\n")
