"""The ``family:`` block of a plant file: intervals on the modal parameters, or a list of member files.

::

    family:
      modes:
        all: {frequency: [0.95, 1.05], damping: [0.5, 2.0], gain: [0.9, 1.1]}
        per_mode:                       # optional: overrides the `all` fields for one mode
          - {mode: 2, frequency: [0.8, 1.2]}
    # or
    family:
      members: [device_a.yaml, device_b.yaml]   # plant files, relative to this file

Modes are numbered 1, 2, ... by increasing natural frequency (``higs certify --family`` lists them).
Every problem raises :class:`higs_cli.errors.InputError` naming the file and the field. This module
returns the file's content (:class:`FamilySpec`); :func:`higs_cli.family.make_family` resolves it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from higs_cli.data import resolve
from higs_cli.errors import InputError
from higs_cli.io.yaml_fields import as_number, check_keys, describe_value, read_yaml, require_mapping
from higs_cli.plant import Plant

FAMILY_KEYS = ("modes", "members")
MODES_KEYS = ("all", "per_mode")
RANGE_KEYS = ("frequency", "damping", "gain")
PER_MODE_KEYS = ("mode",) + RANGE_KEYS
MAX_MEMBERS = 1000


@dataclass(frozen=True)
class FamilySpec:
    """The ``family:`` block as written: scale intervals (lo, hi), or member plants."""

    nominal: Plant
    source: str
    all_modes: dict[str, tuple[float, float]]  # field -> (lo, hi); absent field: [1, 1]
    per_mode: tuple[tuple[int, dict[str, tuple[float, float]]], ...]  # (mode number, fields), in file order
    members: tuple[Plant, ...]

    @property
    def kind(self) -> str:
        return "members" if self.members else "modes"


def _interval(obj: Any, src: str, where: str) -> tuple[float, float]:
    if not isinstance(obj, list) or len(obj) != 2:
        raise InputError(src, where, f"expected [lo, hi] (two positive scale factors), got {describe_value(obj)}")
    lo = as_number(obj[0], src, f"{where}[0]", minimum=0.0, strict_min=True)
    hi = as_number(obj[1], src, f"{where}[1]", minimum=0.0, strict_min=True)
    if lo > hi:
        raise InputError(src, where, f"expected lo <= hi, got [{lo:g}, {hi:g}]")
    return lo, hi


def _ranges(obj: Any, src: str, where: str, keys: tuple[str, ...]) -> dict[str, tuple[float, float]]:
    m = require_mapping(obj, src, where)
    check_keys(m, keys, src, where)
    return {k: _interval(m[k], src, f"{where}.{k}") for k in RANGE_KEYS if k in m}


def load_family(path: str | os.PathLike) -> FamilySpec:
    """Load a plant file with a ``family:`` block.

    Parameters
    ----------
    path : str or os.PathLike
        The plant file (or a bundled plant's name).

    Returns
    -------
    FamilySpec
        The nominal plant and the family as written.

    Raises
    ------
    InputError
        One line naming the file and the field (also when the file has no ``family:`` block).
    """
    from higs_cli.io.files import load_plant, parse_plant

    path = resolve(path, "plant")
    src = str(path)
    data = require_mapping(read_yaml(path), src, "")
    nominal = parse_plant(data, src, base_dir=Path(path).parent)
    if data.get("family") is None:
        raise InputError(src, "family", "missing: --family needs a family block (modes: intervals or members: files)")
    fam = require_mapping(data["family"], src, "family")
    check_keys(fam, FAMILY_KEYS, src, "family")
    if ("modes" in fam) == ("members" in fam):
        raise InputError(src, "family", "expected exactly one of modes or members")
    if "members" in fam:
        lst = fam["members"]
        if not isinstance(lst, list) or not 1 <= len(lst) <= MAX_MEMBERS:
            raise InputError(src, "family.members", f"expected a list of 1 to {MAX_MEMBERS} plant files, "
                             f"got {describe_value(lst)}")
        members = []
        for i, item in enumerate(lst):
            if not isinstance(item, str) or not item.strip():
                raise InputError(src, f"family.members[{i}]", f"expected a plant file name, got {describe_value(item)}")
            p = Path(item) if Path(item).is_absolute() else Path(path).parent / item
            if not p.is_file():
                raise InputError(src, f"family.members[{i}]", f"no such file: {p}")
            members.append(load_plant(p))
        shapes = {(m.shape) for m in members}
        if len(shapes) != 1 or members[0].shape != nominal.shape:
            raise InputError(src, "family.members", f"expected every member {nominal.shape[0]}x{nominal.shape[1]} "
                             "like the nominal plant")
        return FamilySpec(nominal, src, {}, (), tuple(members))
    modes = require_mapping(fam["modes"], src, "family.modes")
    check_keys(modes, MODES_KEYS, src, "family.modes")
    all_modes = _ranges(modes["all"], src, "family.modes.all", RANGE_KEYS) if modes.get("all") is not None else {}
    per = []
    lst = modes.get("per_mode") or []
    if not isinstance(lst, list):
        raise InputError(src, "family.modes.per_mode", f"expected a list of mappings, got {describe_value(lst)}")
    for i, item in enumerate(lst):
        where = f"family.modes.per_mode[{i}]"
        m = require_mapping(item, src, where)
        if "mode" not in m:
            raise InputError(src, f"{where}.mode", "missing (the mode number, 1 = lowest natural frequency)")
        k = m["mode"]
        if isinstance(k, bool) or not isinstance(k, (int, float)) or float(k) != int(k) or int(k) < 1:
            raise InputError(src, f"{where}.mode", f"expected a mode number >= 1, got {describe_value(k)}")
        per.append((int(k), _ranges(m, src, where, PER_MODE_KEYS)))
    if not all_modes and not any(r for _, r in per):
        raise InputError(src, "family.modes", "expected at least one interval (all: or per_mode:)")
    if nominal.ss is None:
        raise InputError(src, "family.modes", "needs a state-space model (the plant has FRD data only)")
    return FamilySpec(nominal, src, all_modes, tuple(per), ())
