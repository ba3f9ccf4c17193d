"""Files are what they claim: regular-file checks, byte limits, safe output targets.

Inputs are opened only when they are regular files (a FIFO would block forever, ``/dev/zero``
never ends), and their size is checked before anything is read. Outputs never replace an input
of the same run (compared by resolved path and by inode) and never rename over a special file:
a FIFO or a character device (``/dev/stdout``, ``/dev/null``) is written through, anything else
that is not a regular file is refused. Every failure is one :class:`higs_cli.errors.InputError`.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import IO, Iterable

from higs_cli.errors import InputError

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def kind_of(mode: int) -> str:
    """Plain words for a non-regular file type (``a FIFO (named pipe)``, ``a folder``, ...)."""
    for test, words in _KINDS:
        if test(mode):
            return words
    return "not a regular file"


def _stat_input(path: str | os.PathLike, src: str, field: str) -> os.stat_result:
    try:
        return os.stat(path)
    except FileNotFoundError:
        raise InputError(src, field, f"{path}: file not found") from None
    except OSError as exc:
        raise InputError(src, field, f"{path}: cannot read: {exc.strerror or exc}") from None


def check_input(path: str | os.PathLike, src: str, field: str = "", *, max_bytes: int | None = None,
                what: str = "file") -> os.stat_result:
    """Refuse ``path`` unless it is a regular file of at most ``max_bytes`` bytes (nothing is read).

    Parameters
    ----------
    path : str or os.PathLike
        The input file.
    src, field : str
        The file and field named in the error (``src`` is the file itself for a top-level input).
    max_bytes : int, optional
        Largest accepted size.
    what : str
        What the file should be, in plain words (``a YAML file``).

    Returns
    -------
    os.stat_result
        The file's status (size, inode).
    """
    st = _stat_input(path, src, field)
    if not stat.S_ISREG(st.st_mode):
        raise InputError(src, field, f"expected {what}, got {kind_of(st.st_mode)}"
                         + ("" if str(path) == src else f" ({path})"))
    if max_bytes is not None and st.st_size > max_bytes:
        raise InputError(src, field, f"{Path(path).name} is {st.st_size} bytes; at most {max_bytes} expected")
    return st


def open_input(path: str | os.PathLike, src: str, field: str = "", *, max_bytes: int | None = None,
               what: str = "file") -> IO[bytes]:
    """Open a regular input file for reading, without ever blocking on a FIFO swapped in meanwhile.

    The file is opened non-blocking and checked again through its descriptor (``fstat``), so a
    path replaced by a FIFO or device between the check and the open is still refused.
    """
    check_input(path, src, field, max_bytes=max_bytes, what=what)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise InputError(src, field, f"{path}: cannot read: {exc.strerror or exc}") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode) or (max_bytes is not None and st.st_size > max_bytes):
        os.close(fd)
        check_input(path, src, field, max_bytes=max_bytes, what=what)  # raises with the reason
        raise InputError(src, field, f"{path}: changed while it was opened")
    if hasattr(os, "set_blocking"):
        os.set_blocking(fd, True)
    return os.fdopen(fd, "rb")


def read_input_bytes(path: str | os.PathLike, src: str, field: str = "", *, max_bytes: int,
                     what: str = "file") -> bytes:
    """The bytes of a regular file of at most ``max_bytes`` bytes (never more is read)."""
    with open_input(path, src, field, max_bytes=max_bytes, what=what) as fh:
        try:
            data = fh.read(max_bytes + 1)
        except OSError as exc:
            raise InputError(src, field, f"{path}: cannot read: {exc.strerror or exc}") from None
    if len(data) > max_bytes:  # grew while we read it
        raise InputError(src, field, f"{Path(path).name} is more than {max_bytes} bytes")
    return data


# ---------------------------------------------------------------- outputs
def output_error(path: str | os.PathLike, exc: OSError) -> InputError:
    """The one-line error for an OSError while writing ``path`` (read-only folder, full disk, ...)."""
    reason = exc.strerror or type(exc).__name__
    name = exc.filename if isinstance(exc.filename, str) and exc.filename else str(path)
    if name != str(path) and Path(name).name.startswith("."):  # our temporary file: name the target
        name = str(path)
    return InputError(str(path), "", f"cannot write {name}: {reason}")


def _same_file(a: os.stat_result, b: os.stat_result) -> bool:
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


def check_output(path: str | os.PathLike | None, inputs: Iterable[str | os.PathLike | None] = (), *,
                 folder: bool = False, what: str = "output") -> None:
    """Refuse an output target that would destroy an input or cannot be a file (or folder).

    Parameters
    ----------
    path : str or os.PathLike
        The output file (``folder=False``) or report folder (``folder=True``). ``-`` (stdout) passes.
    inputs : iterable of paths
        The input files of the same run; the output may be none of them (resolved path or inode).
    folder : bool
        The output is a folder (a report): an existing file there is refused.
    what : str
        The output's role, named in the error (``--json``-free words: ``the results file``).
    """
    if path is None or str(path) == "-":
        return
    text = str(path)
    if text.strip() == "":
        raise InputError("argument", what, "expected a file name, got an empty text")
    p = Path(path)
    try:
        st = os.stat(p)
    except OSError:
        st = None
    if st is not None:
        if folder and not stat.S_ISDIR(st.st_mode):
            raise InputError(text, "", f"{what}: expected a folder, got {'a file' if stat.S_ISREG(st.st_mode) else kind_of(st.st_mode)}")
        if not folder and stat.S_ISDIR(st.st_mode):
            raise InputError(text, "", f"{what}: expected a file name, got a folder")
    resolved = p.resolve()
    for inp in inputs:
        if inp is None or str(inp) in ("", "-"):
            continue
        same = Path(inp).resolve() == resolved
        if not same and st is not None:
            try:
                same = _same_file(os.stat(inp), st)
            except OSError:
                same = False
        if same:
            raise InputError(text, "", f"{what} is also an input of this run ({inp}); refusing to overwrite it")


def check_outputs(outputs: Iterable[tuple[str | os.PathLike | None, str]],
                  inputs: Iterable[str | os.PathLike | None] = ()) -> None:
    """:func:`check_output` for each ``(path, role)``; a role ending in ``folder`` is a folder.

    The outputs must also differ from each other (two roles writing one file lose one of them).
    """
    inputs = [i for i in inputs if i is not None]
    seen: list[tuple[str | os.PathLike, str]] = []
    for path, role in outputs:
        if path is None or str(path) == "-":
            continue
        check_output(path, inputs + [p for p, _ in seen], folder=role.endswith("folder"), what=role)
        seen.append((path, role))


class report_folder:  # noqa: N801 - used as a context manager, reads like a function
    """``with report_folder(path) as folder:`` write a report; a failure leaves nothing half-written.

    A new folder is built under a temporary name beside ``path`` and renamed to ``path`` at the
    end (removed on failure). An existing folder is written in place; on failure, the files the
    report created there are removed again (files that were there before are kept). An existing
    file at ``path`` is refused, and every OSError is one :class:`InputError`.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._tmp: Path | None = None
        self._before: set[str] = set()

    def __enter__(self) -> Path:
        import tempfile

        check_output(self.path, folder=True, what="the report folder")
        try:
            if self.path.is_dir():
                self._before = set(os.listdir(self.path))
                return self.path
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=self.path.parent))
            os.chmod(self._tmp, 0o777 & ~_umask())
        except OSError as exc:
            raise output_error(self.path, exc) from None
        return self._tmp

    def __exit__(self, kind, exc, tb) -> bool:
        import shutil

        if kind is None:
            if self._tmp is not None:
                try:
                    os.rename(self._tmp, self.path)
                except OSError as err:
                    shutil.rmtree(self._tmp, ignore_errors=True)
                    raise output_error(self.path, err) from None
            return False
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
        else:
            for name in set(os.listdir(self.path)) - self._before:
                target = self.path / name
                shutil.rmtree(target, ignore_errors=True) if target.is_dir() else target.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise output_error(self.path, exc) from None
        return False


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
