"""Bundled data: the MEMS device of the reference paper, the paper's controller and the plant library.

In the repository the files are the root folders ``plants/`` and ``configs/``; the wheel ships them
inside the package (``higs_cli/data/plants``, ``higs_cli/data/configs``, mapped in pyproject.toml), so
they are there after any install, from any working directory. Users name them by their stem: ``mems_2dof`` is the
plant ``plants/mems_2dof.yaml`` and ``mems_2dof_paper`` the controller ``configs/mems_2dof_paper.yaml``
(an existing file of the same name always wins, see :func:`resolve`).
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

KINDS = ("plant", "controller")
_FOLDERS = {"plant": "plants", "controller": "configs"}


def _root() -> Path:
    # the package is installed as a folder (never zipped), so the traversable is a real path; a
    # source checkout run without installing finds the repository's root folders instead
    here = Path(str(resources.files(__name__)))
    return here if (here / "plants").is_dir() else here.parents[1]


def plants_dir() -> Path:
    """Folder of the bundled plant library (``*.yaml``, FRD data in ``data/``)."""
    return _root() / "plants"


def configs_dir() -> Path:
    """Folder of the bundled controller files."""
    return _root() / "configs"


def names(kind: str = "plant") -> list[str]:
    """Stems of the bundled files of one kind (``"plant"`` or ``"controller"``), sorted."""
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {', '.join(KINDS)}, got {kind!r}")
    return sorted(p.stem for p in (_root() / _FOLDERS[kind]).glob("*.yaml"))


def bundled(name: str, kind: str = "plant") -> Path:
    """Path of the bundled file ``name`` (a stem such as ``"mems_2dof"``) of one kind.

    Raises
    ------
    KeyError
        When no bundled file of that kind has that name.
    """
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {', '.join(KINDS)}, got {kind!r}")
    stem = name[:-5] if name.endswith(".yaml") else name
    path = _root() / _FOLDERS[kind] / f"{stem}.yaml"
    if not path.is_file():
        raise KeyError(name)
    return path


def resolve(path_or_name: str | os.PathLike, kind: str = "plant") -> Path:
    """A path as given when it exists, else the bundled file of that name, else the path unchanged.

    Only a bare name (no folder part) is looked up among the bundled files, so a mistyped path is
    reported as the path the user typed.
    """
    path = Path(path_or_name)
    if path.exists() or len(path.parts) != 1:
        return path
    try:
        return bundled(str(path), kind)
    except KeyError:
        return path
