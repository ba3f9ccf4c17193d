"""Plant models in other forms: ``transfer_function:`` blocks and ``state_space: {file: model.mat}``.

A transfer function is realized in minimal state space (:mod:`higs_cli.lti.convert`); a MAT file holds
``A``, ``B``, ``C`` and optionally ``D`` and a descriptor ``E`` as MATLAB's ``save model.mat A B C D E``
writes them (v4-v7, not v7.3/HDF5; dense or sparse). Sizes are read from the file's directory
(``whosmat``) before any array is built.
Every problem raises :class:`InputError` naming the file and the field.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from higs_cli.errors import ArgumentError, InputError
from higs_cli.io.yaml_fields import MAX_ENTRY, MAX_PORTS, check_entries, check_keys, describe_value, require_mapping
from higs_cli.plant import StateSpace

MAX_STATES = 2000
MAX_MAT_BYTES = 256 * 1024 * 1024
TF_KEYS = ("num", "den", "zpk")
ZPK_KEYS = ("zeros", "poles", "gain")
MAT_KEYS = ("file",)
MAT_MATRICES = ("A", "B", "C", "D", "E")  # the variables read from a MAT file; others are ignored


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


def read_mat_state_space(obj: dict, src: str, base_dir: Path) -> tuple[StateSpace, tuple[str, ...]]:
    """``state_space: {file: model.mat}``: A, B, C (and D, E) from a MAT file, sizes checked first.

    Matrices may be stored dense or sparse (as MATLAB saves sparse matrices); a sparse one is read
    as the dense matrix it is, after its shape has passed the size limits. A descriptor matrix
    ``E`` (``E x' = A x + B u``) is applied: ``A := E^-1 A``, ``B := E^-1 B``.

    Returns
    -------
    (StateSpace, tuple of str)
        The model and the notes to report with it (what was done to E).

    Raises
    ------
    InputError
        A missing, misshapen, non-real or non-finite matrix, a singular ``E``, an unreadable file.
    """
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
    for key in ("D", "E"):
        if key in shapes and 0 in shapes[key]:  # D = [] / E = [] in MATLAB: no feedthrough / E = I
            del shapes[key]
    where = f"{field} ({path.name})"
    n = _check_shapes(shapes, src, where)
    from scipy.io import loadmat

    try:
        d = loadmat(str(path), variable_names=[k for k in MAT_MATRICES if k in shapes])
    except Exception as exc:
        raise InputError(src, field, f"not a readable .mat file ({type(exc).__name__})") from None
    mats = {key: _dense(d[key], shapes[key], src, f"{where}: {key}") for key in MAT_MATRICES if key in d}
    if n == 0:
        raise InputError(src, f"{where}: A", "expected at least one state")
    notes: tuple[str, ...] = ()
    if "E" in mats:
        mats["A"], mats["B"], notes = _apply_descriptor(mats["E"], mats["A"], mats["B"], src, f"{where}: E")
    ss = StateSpace(mats["A"], mats["B"], mats["C"], mats.get("D"))
    for arr in (ss.A, ss.B, ss.C, ss.D):
        arr.setflags(write=False)
    return ss, notes



def _dense(value: Any, shape: tuple[int, ...], src: str, field: str) -> np.ndarray:
    """A MAT variable (dense array or scipy.sparse matrix) as a real float matrix of ``shape``.

    ``shape`` comes from the file's directory and has passed the size limits, so densifying a
    sparse matrix allocates at most what a dense file of the same size would.
    """
    import scipy.sparse as sp

    if sp.issparse(value):
        if tuple(value.shape) != tuple(shape):
            raise InputError(src, field, f"the sparse matrix is {value.shape[0]}x{value.shape[1]} but the file's "
                             f"directory says {'x'.join(map(str, shape))}")
        values = np.asarray(value.data)
        if values.dtype.kind not in "fiub" or not np.all(np.isfinite(values)):
            raise InputError(src, field, "expected a real matrix of finite numbers (the sparse matrix holds "
                             + ("complex numbers)" if values.dtype.kind == "c" else "non-numbers or inf/nan)"))
        return np.asarray(value.toarray(), dtype=float)
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiub" or not np.all(np.isfinite(arr)):
        raise InputError(src, field, "expected a real matrix of finite numbers")
    return np.array(arr, dtype=float).reshape(shape[0], shape[1])


# E is refused when its smallest singular value is below n * eps of its largest (the rank tolerance
# of numpy.linalg.matrix_rank): E^-1 A would then be dominated by round-off, not by the model.
def _apply_descriptor(E: np.ndarray, A: np.ndarray, B: np.ndarray, src: str,
                      field: str) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """``(E^-1 A, E^-1 B, notes)``; InputError naming ``E`` when E is singular at double precision."""
    n = A.shape[0]
    if np.array_equal(E, np.eye(n)):
        return A, B, ()
    check_entries(E, src, field)
    sv = np.linalg.svd(E, compute_uv=False)
    tol = sv[0] * n * np.finfo(float).eps
    if not sv[-1] > tol:
        cond = "infinite" if sv[-1] == 0 else f"{sv[0] / sv[-1]:.3g}"
        raise InputError(src, field, f"expected an invertible descriptor matrix (E x' = A x + B u), but E is singular "
                         f"at double precision (condition number {cond}; the smallest singular value {sv[-1]:.3g} "
                         f"is below {tol:.3g}): a descriptor system with algebraic states cannot be read; "
                         "eliminate them first")
    cond = sv[0] / sv[-1]
    if np.count_nonzero(E - np.diag(np.diagonal(E))) == 0:  # diagonal (e.g. masses): exact row scaling
        d = np.diagonal(E)[:, None]
        A2, B2 = A / d, B / d
    else:
        import scipy.linalg

        lu = scipy.linalg.lu_factor(E, check_finite=False)
        A2, B2 = scipy.linalg.lu_solve(lu, A, check_finite=False), scipy.linalg.lu_solve(lu, B, check_finite=False)
    with np.errstate(invalid="ignore"):
        big = max(float(np.max(np.abs(A2), initial=0.0)), float(np.max(np.abs(B2), initial=0.0)))
    if not big <= MAX_ENTRY:   # also NaN
        raise InputError(src, field, f"expected an E whose inverse keeps A and B in double precision range: "
                         f"E^-1 A and E^-1 B reach {big:.3g} (at most {MAX_ENTRY:g}; condition number "
                         f"of E {cond:.3g})")
    return A2, B2, (f"descriptor matrix E of the MAT file applied: A := E^-1 A, B := E^-1 B "
                    f"(condition number of E {cond:.3g})",)


def _mat_directory(path: Path, src: str, field: str) -> dict[str, tuple[int, ...]]:
    from scipy.io import whosmat

    try:
        entries = whosmat(str(path))
    except NotImplementedError:
        raise InputError(src, field, f"{path.name} is a MATLAB v7.3 (HDF5) file; save it with -v7") from None
    except Exception as exc:
        raise InputError(src, field, f"not a readable .mat file ({type(exc).__name__})") from None
    for name, _shape, cls in entries:
        if name in MAT_MATRICES and cls not in NUMERIC_CLASSES:
            raise InputError(src, f"{field} ({path.name}): {name}", f"expected a numeric matrix, got a MATLAB {cls}")
    return {name: tuple(int(s) for s in shape) for name, shape, _cls in entries}


# MATLAB classes a matrix may be saved as (whosmat names them); struct, cell, char, ... are refused
NUMERIC_CLASSES = frozenset({"double", "single", "logical", "sparse", *(f"{u}int{b}" for u in ("", "u") for b in (8, 16, 32, 64))})


def _check_shapes(shapes: dict[str, tuple[int, ...]], src: str, where: str) -> int:
    for key in ("A", "B", "C"):
        if key not in shapes:
            raise InputError(src, f"{where}: {key}", f"missing matrix (the file holds: {', '.join(shapes) or 'nothing'})")
    for key, shape in shapes.items():
        if key in MAT_MATRICES and len(shape) != 2:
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
    if "E" in shapes and shapes["E"] != (n, n):
        raise InputError(src, f"{where}: E", f"expected a {n}x{n} descriptor matrix (like A), got "
                         f"{'x'.join(map(str, shapes['E']))}")
    return n
