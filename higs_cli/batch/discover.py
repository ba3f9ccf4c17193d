"""Which plant files a `higs batch` PATH names (files, folders, globs); reads no file.

A PATH that exists and is not a folder is taken as it is (any extension, any file type: a bad
file, a FIFO or a device becomes an error row in its worker, within the per-plant timeout). A
folder contributes its ``*.yaml`` and ``*.yml`` entries (not its sub-folders, unless
``recursive``). Any other PATH is a glob (``**`` allowed). Duplicates are dropped, order is kept.
A PATH that matches nothing is a usage error.
"""

from __future__ import annotations

import glob
import os
from pathlib import Path
from typing import Sequence

_GLOB_CHARS = set("*?[")


class NoPlants(ValueError):
    """A PATH matched no file (a usage error)."""


def _entry(path: str | os.PathLike) -> bool:
    # exists and is not a folder: regular files, and special files the worker will refuse
    return os.path.exists(path) and not os.path.isdir(path)


def discover(paths: Sequence[str], *, recursive: bool = False) -> list[str]:
    """Plant files named by ``paths`` (files, folders, globs), in order, without duplicates."""
    out: list[str] = []
    seen: set[str] = set()
    for raw in paths:
        p = Path(raw)
        if _entry(p):
            found = [str(p)]
        elif p.is_dir():
            pat = "**/*" if recursive else "*"
            found = sorted(str(f) for ext in (".yaml", ".yml") for f in p.glob(pat + ext) if _entry(f))
        elif _GLOB_CHARS & set(raw):
            found = sorted(f for f in glob.glob(raw, recursive=True) if _entry(f))
        else:
            raise NoPlants(f"{raw}: no such file or folder")
        if not found:
            raise NoPlants(f"{raw}: matches no plant file (*.yaml)")
        for f in found:
            key = str(Path(f).resolve())
            if key not in seen:
                seen.add(key)
                out.append(f)
    return out
