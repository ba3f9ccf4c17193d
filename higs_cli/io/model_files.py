"""Plant models in other forms: ``transfer_function:`` blocks and ``state_space: {file: model.mat}``.

A transfer function is realized in minimal state space (:mod:`higs_cli.lti.convert`); a MAT file holds
``A``, ``B``, ``C`` and optionally ``D`` as MATLAB's ``save model.mat A B C D`` writes them (v4-v7,
not v7.3/HDF5). Sizes are read from the file's directory (``whosmat``) before any array is built.
Every problem raises :class:`InputError` naming the file and the field.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from higs_cli.errors import ArgumentError, InputError
from higs_cli.io.yaml_fields import MAX_PORTS, check_keys, describe_value, require_mapping
from higs_cli.plant import StateSpace

MAX_STATES = 2000
MAX_MAT_BYTES = 256 * 1024 * 1024
TF_KEYS = ("num", "den", "zpk")
ZPK_KEYS = ("zeros", "poles", "gain")
MAT_KEYS = ("file",)


def parse_transfer_function(obj: Any, src: str) -> StateSpace:
    """``transfer_function: {num: ..., den: ...}`` or ``{zpk: {zeros, poles, gain}}`` -> minimal StateSpace."""
    from higs_cli.lti.convert import tf_to_ss, zpk_to_ss

    m = require_mapping(obj, src, "transfer_function")
    check_keys(m, TF_KEYS, src, "transfer_function")
    try:
        if "zpk" in m:
            if "num" in m or "den" in m:
                raise InputError(src, "transfer_function.zpk", "give num/den or zpk, not both")
            z = require_mapping(m["zpk"], src, "transfer_function.zpk")
            check_keys(z, ZPK_KEYS, src, "transfer_function.zpk")
            for key in ("poles", "gain"):
                if key not in z:
                    raise InputError(src, f"transfer_function.zpk.{key}", "missing required key")
            return zpk_to_ss(z.get("zeros") or [], z["poles"], z["gain"])
        for key in ("num", "den"):
            if m.get(key) is None:
                raise InputError(src, f"transfer_function.{key}", "missing: coefficients, highest power first "
                                 "(or num[i][j] lists per output i and input j)")
        return tf_to_ss(m["num"], m["den"])
    except ArgumentError as exc:
        where = "transfer_function.zpk." if "zpk" in m else "transfer_function."
        raise InputError(src, where + exc.argument, exc.expected) from None


def read_mat_state_space(obj: dict, src: str, base_dir: Path) -> StateSpace:
    """``state_space: {file: model.mat}``: A, B, C (and D) from a MAT file, sizes checked first."""
    check_keys(obj, MAT_KEYS, src, "state_space")
    fname = obj["file"]
    field = "state_space.file"
    if not isinstance(fname, str) or not fname:
        raise InputError(src, field, f"expected a file name, got {describe_value(fname)}")
    path = base_dir / fname
    if path.suffix.lower() != ".mat":
        raise InputError(src, field, f"expected a .mat file (MATLAB save A B C D), got {path.name}")
    from higs_cli.io.safe_paths import check_input

    if not os.path.lexists(path):
        raise InputError(src, field, f"data file {path} not found")
    check_input(path, src, field, max_bytes=MAX_MAT_BYTES, what="a regular .mat file")
    shapes = _mat_directory(path, src, field)
    if "D" in shapes and 0 in shapes["D"]:  # D = [] in MATLAB: no feedthrough
        del shapes["D"]
    n = _check_shapes(shapes, src, f"{field} ({path.name})")
    from scipy.io import loadmat

    try:
        d = loadmat(str(path), variable_names=[k for k in ("A", "B", "C", "D") if k in shapes])
    except Exception as exc:
        raise InputError(src, field, f"not a readable .mat file ({type(exc).__name__})") from None
    mats = {}
    for key in ("A", "B", "C", "D"):
        if key not in d:
            continue
        arr = np.asarray(d[key])
        if arr.dtype.kind not in "fiub" or not np.all(np.isfinite(arr)):
            raise InputError(src, f"{field} ({path.name}): {key}", "expected a real matrix of finite numbers")
        mats[key] = np.array(arr, dtype=float).reshape(shapes[key][0], shapes[key][1])
    if n == 0:
        raise InputError(src, f"{field} ({path.name}): A", "expected at least one state")
    ss = StateSpace(mats["A"], mats["B"], mats["C"], mats.get("D"))
    for arr in (ss.A, ss.B, ss.C, ss.D):
        arr.setflags(write=False)
    return ss


def _mat_directory(path: Path, src: str, field: str) -> dict[str, tuple[int, ...]]:
    from scipy.io import whosmat

    try:
        entries = whosmat(str(path))
    except NotImplementedError:
        raise InputError(src, field, f"{path.name} is a MATLAB v7.3 (HDF5) file; save it with -v7") from None
    except Exception as exc:
        raise InputError(src, field, f"not a readable .mat file ({type(exc).__name__})") from None
    return {name: tuple(int(s) for s in shape) for name, shape, _cls in entries}


def _check_shapes(shapes: dict[str, tuple[int, ...]], src: str, where: str) -> int:
    for key in ("A", "B", "C"):
        if key not in shapes:
            raise InputError(src, f"{where}: {key}", f"missing matrix (the file holds: {', '.join(shapes) or 'nothing'})")
    for key, shape in shapes.items():
        if key in ("A", "B", "C", "D") and len(shape) != 2:
            raise InputError(src, f"{where}: {key}", f"expected a matrix, got shape {shape}")
    (n, n2), (nb, m), (p, nc) = shapes["A"], shapes["B"], shapes["C"]
    if n != n2 or n > MAX_STATES:
        raise InputError(src, f"{where}: A", f"expected a square matrix with at most {MAX_STATES} states, got {n}x{n2}")
    if nb != n or not 1 <= m <= MAX_PORTS:
        raise InputError(src, f"{where}: B", f"expected {n} rows and 1 to {MAX_PORTS} columns, got {nb}x{m}")
    if nc != n or not 1 <= p <= MAX_PORTS:
        raise InputError(src, f"{where}: C", f"expected {n} columns and 1 to {MAX_PORTS} rows, got {p}x{nc}")
    if "D" in shapes and shapes["D"] != (p, m):
        raise InputError(src, f"{where}: D", f"expected {p}x{m} (outputs x inputs), got "
                         f"{'x'.join(map(str, shapes['D']))}")
    return n
