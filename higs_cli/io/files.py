"""Reading plant and controller files (YAML, safe loading) with one-line errors.

Every problem raises :class:`higs_cli.errors.InputError` naming the file, the field and what
was expected. Sizes are checked before arrays are built; nothing in a file is executed.
"""

from __future__ import annotations

import difflib
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from higs_cli.controller import CONTROLLER_TYPES, Controller
from higs_cli.data import resolve
from higs_cli.errors import InputError
from higs_cli.io.yaml_fields import (
    MAX_PORTS,
    as_matrix,
    as_names,
    as_number,
    check_entries,
    check_keys,
    describe_value,
    parse_implementation,
    read_yaml,
    require_mapping,
)
from higs_cli.plant import FrequencyData, Implementation, Plant, Precision, StateSpace
from higs_cli.verdicts import Verdict

MAX_STATES = 2000

PLANT_KEYS = ("name", "description", "source", "state_space", "transfer_function", "precision", "frd",
              "inputs", "outputs", "implementation", "expect",
              "family")  # family: read by higs_cli.io.family_files (``--family``), ignored here
SS_KEYS = ("A", "B", "C", "D")
FRD_KEYS = ("file", "frequency_unit")
EXPECT_KEYS = ("verdict", "design")
CONTROLLER_FILE_KEYS = ("name", "description", "controller", "implementation", "design")
CONTROLLER_KEYS = ("type", "k_h", "omega_h")


# ---------------------------------------------------------------- plant files
def load_plant(path: str | os.PathLike) -> Plant:
    """Load and validate a plant file.

    Parameters
    ----------
    path : str or os.PathLike
        A plant file (YAML), or a bare name that is not a file (``mems_2dof``): a bundled plant
        (:mod:`higs_cli.data`).

    Returns
    -------
    Plant
        The validated plant.

    Raises
    ------
    InputError
        One line naming the file, the field and what was expected.

    Examples
    --------
    >>> from higs_cli import load_plant
    >>> mems = load_plant("mems_2dof")                   # bundled: the 2-DOF MEMS nanopositioner
    >>> mems.ss.n_states, mems.ss.n_inputs, mems.implementation.sample_rate_hz
    (4, 2, 80000.0)
    >>> load_plant("no_such_plant")
    Traceback (most recent call last):
    ...
    higs_cli.errors.InputError: no_such_plant: ...
    """
    path = resolve(path, "plant")
    src = str(path)
    data = require_mapping(read_yaml(path), src, "")
    return parse_plant(data, src, base_dir=Path(path).parent)


def parse_plant(data: dict, src: str, base_dir: Path) -> Plant:
    if "controller" in data and "state_space" not in data and "frd" not in data:
        raise InputError(src, "state_space", "missing: this looks like a controller file, not a plant file "
                         "(give it to --controller)")
    check_keys(data, PLANT_KEYS, src, "")
    if "name" not in data:
        raise InputError(src, "name", "missing required key (the plant's name)")
    name = data["name"]
    if not isinstance(name, (str, int, float)) or isinstance(name, bool) or str(name).strip() == "":
        raise InputError(src, "name", f"expected a non-empty text, got {describe_value(name)}")
    name = str(name)
    desc = data.get("description", "") or ""
    if not isinstance(desc, str):
        raise InputError(src, "description", f"expected text, got {describe_value(desc)}")
    source_doc = data.get("source", "") or ""
    if not isinstance(source_doc, str):
        raise InputError(src, "source", f"expected text, got {describe_value(source_doc)}")
    if all(data.get(k) is None for k in ("state_space", "transfer_function", "frd")):  # empty = absent
        raise InputError(src, "state_space",
                         "missing: a plant needs state_space, frd, or both (or transfer_function for state_space)")

    ss = halfs = None
    notes: tuple[str, ...] = ()
    if data.get("state_space") is not None and data.get("transfer_function") is not None:
        raise InputError(src, "transfer_function", "give state_space or transfer_function, not both")
    if data.get("transfer_function") is not None:
        from higs_cli.io.model_files import parse_transfer_function

        ss = parse_transfer_function(data["transfer_function"], src)
    elif isinstance(data.get("state_space"), dict) and "file" in data["state_space"]:
        from higs_cli.io.model_files import read_mat_state_space

        ss, notes = read_mat_state_space(data["state_space"], src, base_dir)
    elif data.get("state_space") is not None:
        ss, halfs = _parse_state_space(data["state_space"], src)
    if ss is not None:
        mat_file = data["state_space"].get("file") if isinstance(data.get("state_space"), dict) else None
        for key in ("A", "B", "C", "D"):
            where = (f"state_space.{key}" if mat_file is None and data.get("transfer_function") is None else
                     f"state_space.file ({Path(str(mat_file)).name}): {key}" if mat_file is not None else
                     f"transfer_function (its realization's {key})")
            check_entries(getattr(ss, key), src, where)
    precision = None
    if data.get("precision") is not None:
        if ss is None:
            raise InputError(src, "precision", "applies to state_space matrices, but there is none")
        if halfs is None and data["precision"] == "auto":
            raise InputError(src, "precision", "'auto' needs matrices printed in the plant file; give a number")
        if data.get("transfer_function") is not None:
            raise InputError(src, "precision", "applies to state_space matrices, not to a transfer function")
        precision = _parse_precision(data["precision"], ss, halfs, src)
    frd = None
    if data.get("frd") is not None:
        frd = _parse_frd(data["frd"], src, base_dir)
        if ss is not None and frd.shape != (ss.n_outputs, ss.n_inputs):
            raise InputError(src, "frd.file", f"data are {frd.shape[0]}x{frd.shape[1]} but the model is "
                             f"{ss.n_outputs}x{ss.n_inputs}")
    p, m = (ss.n_outputs, ss.n_inputs) if ss is not None else frd.shape  # type: ignore[union-attr]
    inputs = as_names(data["inputs"], m, src, "inputs") if data.get("inputs") is not None else ()
    outputs = as_names(data["outputs"], p, src, "outputs") if data.get("outputs") is not None else ()
    impl = parse_implementation(data["implementation"], src) if data.get("implementation") is not None \
        else Implementation()
    if impl.output_limit is not None and len(impl.output_limit) not in (1, m):
        raise InputError(src, "implementation.output_limit", f"expected 1 or {m} limits, got {len(impl.output_limit)}")
    expect: dict[str, Any] = {}
    if data.get("expect") is not None:
        e = require_mapping(data["expect"], src, "expect")
        check_keys(e, EXPECT_KEYS, src, "expect")
        if "verdict" in e:
            if e["verdict"] not in tuple(Verdict):
                raise InputError(src, "expect.verdict", f"expected one of {', '.join(Verdict)}, got {describe_value(e['verdict'])}")
            expect["verdict"] = e["verdict"]
        if "design" in e:  # batch: `designed` makes a design the step cannot apply to a failure, not a skip
            if e["design"] not in ("designed", "skipped"):
                raise InputError(src, "expect.design", f"expected designed or skipped, got {describe_value(e['design'])}")
            expect["design"] = e["design"]
    full_desc = desc if not source_doc else (desc + ("\n" if desc else "") + f"Source: {source_doc}")
    return Plant(name=name, ss=ss, frd=frd, precision=precision, description=full_desc.strip(),
                 inputs=inputs, outputs=outputs, implementation=impl, expect=expect, source_file=src,
                 notes=notes)


def _parse_state_space(obj: Any, src: str) -> tuple[StateSpace, dict[str, np.ndarray]]:
    m = require_mapping(obj, src, "state_space")
    check_keys(m, SS_KEYS, src, "state_space")
    for key in ("A", "B", "C"):
        if key not in m:
            raise InputError(src, f"state_space.{key}", "missing required matrix")
    A, hA = as_matrix(m["A"], src, "state_space.A", max_rows=MAX_STATES, max_cols=MAX_STATES)
    n = A.shape[0]
    if A.shape != (n, n):
        raise InputError(src, "state_space.A", f"expected a square matrix, got {A.shape[0]}x{A.shape[1]}")
    B, hB = as_matrix(m["B"], src, "state_space.B", max_rows=MAX_STATES, max_cols=MAX_PORTS)
    if B.shape[0] != n:
        raise InputError(src, "state_space.B", f"expected {n} rows (one per state), got {B.shape[0]}")
    C, hC = as_matrix(m["C"], src, "state_space.C", max_rows=MAX_PORTS, max_cols=MAX_STATES)
    if C.shape[1] != n:
        raise InputError(src, "state_space.C", f"expected {n} columns (one per state), got {C.shape[1]}")
    p, mi = C.shape[0], B.shape[1]
    if m.get("D") is None:
        D, hD = np.zeros((p, mi)), np.zeros((p, mi))
    else:
        D, hD = as_matrix(m["D"], src, "state_space.D", max_rows=MAX_PORTS, max_cols=MAX_PORTS)
        if D.shape != (p, mi):
            raise InputError(src, "state_space.D", f"expected {p}x{mi} (outputs x inputs), got {D.shape[0]}x{D.shape[1]}")
    for arr in (A, B, C, D):
        arr.setflags(write=False)
    return StateSpace(A, B, C, D), {"A": hA, "B": hB, "C": hC, "D": hD}


def _parse_precision(obj: Any, ss: StateSpace, halfs: dict[str, np.ndarray] | None, src: str) -> Precision:
    if obj == "auto":
        assert halfs is not None
        return Precision(halfs["A"], halfs["B"], halfs["C"], halfs["D"], mode="auto")
    if isinstance(obj, str):
        raise InputError(src, "precision", f"expected 'auto' or a number >= 0, got {obj!r}")
    eps = as_number(obj, src, "precision", minimum=0)
    return Precision(*(np.full(M.shape, eps) for M in (ss.A, ss.B, ss.C, ss.D)), mode="uniform")


def _parse_frd(obj: Any, src: str, base_dir: Path) -> FrequencyData:
    m = require_mapping(obj, src, "frd")
    check_keys(m, FRD_KEYS, src, "frd")
    if "file" not in m:
        raise InputError(src, "frd.file", "missing: the data file (.csv, .npz or .mat)")
    fname = m["file"]
    if not isinstance(fname, str) or not fname:
        raise InputError(src, "frd.file", f"expected a file name, got {describe_value(fname)}")
    path = (base_dir / fname)
    from higs_cli.io.frd_files import header_unit, read_frd

    named = header_unit(path)  # a CSV header frequency_hz / frequency_rad_s names its unit
    unit = m.get("frequency_unit", "rad/s" if named == "rad/s" else "Hz")
    units = {"hz": 2 * math.pi, "rad/s": 1.0}
    if not isinstance(unit, str) or unit.lower() not in units:
        raise InputError(src, "frd.frequency_unit", f"expected Hz or rad/s, got {describe_value(unit)}")
    if named is not None and named != unit.lower():
        raise InputError(src, "frd.frequency_unit", f"{unit} contradicts the frequency column of {fname}, whose "
                         f"header says frequency_{'rad_s' if named == 'rad/s' else 'hz'}; expected {named} or no "
                         "frequency_unit")

    freq, resp = read_frd(path, src)
    omega = freq * units[unit.lower()]
    omega.setflags(write=False)
    resp.setflags(write=False)
    return FrequencyData(omega_rad_s=omega, response=resp, source=str(path))



# ---------------------------------------------------------------- controller files
def load_controller(path: str | os.PathLike) -> Controller:
    """Load and validate a controller file.

    Parameters
    ----------
    path : str or os.PathLike
        A controller file (YAML), or a bare name that is not a file (``mems_2dof_paper``): a bundled
        controller (:mod:`higs_cli.data`).

    Returns
    -------
    Controller
        The validated controller.

    Raises
    ------
    InputError
        One line naming the file, the field and what was expected.

    Examples
    --------
    >>> from higs_cli import load_controller
    >>> c = load_controller("mems_2dof_paper")            # bundled: the published multi-HIGS design
    >>> c.type, c.k_h, c.implementation.sample_rate_hz
    ('multi_higs', (0.5617, 0.6003), 80000.0)
    """
    path = resolve(path, "controller")
    src = str(path)
    data = require_mapping(read_yaml(path), src, "")
    return parse_controller(data, src)


def parse_controller(data: dict, src: str) -> Controller:
    if "controller" not in data and ("state_space" in data or "frd" in data):
        raise InputError(src, "controller", "missing: this looks like a plant file, not a controller file")
    check_keys(data, CONTROLLER_FILE_KEYS, src, "")
    if "controller" not in data:
        raise InputError(src, "controller", "missing required block (type, k_h, omega_h)")
    c = require_mapping(data["controller"], src, "controller")
    check_keys(c, CONTROLLER_KEYS, src, "controller")
    for key in CONTROLLER_KEYS:
        if key not in c:
            raise InputError(src, f"controller.{key}", "missing required key")
    ctype = c["type"]
    if ctype not in CONTROLLER_TYPES:
        hint = difflib.get_close_matches(str(ctype), CONTROLLER_TYPES, n=1, cutoff=0.5)
        extra = f" (did you mean '{hint[0]}'?)" if hint else ""
        raise InputError(src, "controller.type", f"expected one of {', '.join(CONTROLLER_TYPES)}, got {describe_value(ctype)}{extra}")
    k_h = _number_list(c["k_h"], src, "controller.k_h", positive=True)
    omega_h = _number_list(c["omega_h"], src, "controller.omega_h", positive=False)
    want = {"higs": 1, "cascade_higs": 2}.get(ctype)
    if want is not None:
        for key, vals in (("k_h", k_h), ("omega_h", omega_h)):
            if len(vals) != want:
                raise InputError(src, f"controller.{key}", f"{ctype} expects {want} value(s), got {len(vals)}")
    elif len(k_h) != len(omega_h):
        raise InputError(src, "controller.omega_h", f"expected {len(k_h)} values (one per channel, like k_h), got {len(omega_h)}")
    impl = parse_implementation(data["implementation"], src) if data.get("implementation") is not None else None
    name = data.get("name", "")
    if not isinstance(name, str):
        raise InputError(src, "name", f"expected text, got {describe_value(name)}")
    design = data.get("design") or {}
    if not isinstance(design, dict):
        raise InputError(src, "design", f"expected a mapping, got {describe_value(design)}")
    ctrl = Controller(type=ctype, k_h=k_h, omega_h=omega_h, implementation=impl, name=name, extra=dict(design),
                      source_file=src)
    bad = ctrl.cascade_violations()
    if bad:
        raise InputError(src, "controller.omega_h", f"cascade NNI condition violated: {bad[0]}")
    return ctrl


def _number_list(obj: Any, src: str, where: str, *, positive: bool) -> tuple[float, ...]:
    items = obj if isinstance(obj, list) else [obj]
    if not 1 <= len(items) <= MAX_PORTS:
        raise InputError(src, where, f"expected 1 to {MAX_PORTS} numbers, got {len(items)}")
    out = []
    for i, v in enumerate(items):
        w = f"{where}[{i}]" if isinstance(obj, list) else where
        out.append(as_number(v, src, w, minimum=0, strict_min=positive))
    return tuple(out)


def check_controller_fits(plant: Plant, ctrl: Controller, ctrl_src: str | None = None) -> None:
    """The controller closes the plant's channels: raise InputError if the sizes do not fit.

    Errors name ``ctrl_src``, else the file the controller was read from (``ctrl.source_file``).
    """
    src = ctrl_src or ctrl.source_file or "controller"
    p, m = plant.shape
    if p != m:
        raise InputError(plant.source_file or plant.name, "state_space",
                         f"a HIGS loop needs a square plant, got {p} outputs x {m} inputs")
    if ctrl.type in ("higs", "cascade_higs") and p != 1:
        raise InputError(src, "controller.type", f"{ctrl.type} is SISO but the plant has {p} channels; use multi_higs")
    if ctrl.type == "multi_higs" and len(ctrl.k_h) != p:
        raise InputError(src, "controller.k_h", f"expected {p} gains (one per plant channel), got {len(ctrl.k_h)}")
    limit = ctrl.implementation.output_limit if ctrl.implementation is not None else None
    if limit is not None and len(limit) not in (1, m):
        raise InputError(src, "implementation.output_limit",
                         f"expected 1 or {m} values (one per plant channel), got {len(limit)}")
