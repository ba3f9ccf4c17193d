"""Reading plant and controller files (YAML, safe loading) with one-line errors.

Every problem raises :class:`higs_cli.errors.InputError` naming the file, the field and what
was expected. Sizes are checked before arrays are built; nothing in a file is executed.
"""

from __future__ import annotations

import difflib
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .controller import CONTROLLER_TYPES, Controller
from .errors import InputError
from .plant import FrequencyData, Implementation, Plant, Precision, StateSpace

MAX_FILE_BYTES = 32 * 1024 * 1024
MAX_STATES = 2000
MAX_PORTS = 64
MAX_FRD_POINTS = 2_000_000
MAX_NESTING = 32

PLANT_KEYS = ("name", "description", "source", "state_space", "precision", "frd", "inputs",
              "outputs", "implementation", "expect")
SS_KEYS = ("A", "B", "C", "D")
FRD_KEYS = ("file", "frequency_unit")
IMPL_KEYS = ("sample_rate_hz", "delay_samples", "output_limit")
EXPECT_KEYS = ("verdict",)
VERDICTS = ("strictly_ni", "ni", "ni_within_precision", "not_ni")
CONTROLLER_FILE_KEYS = ("name", "description", "controller", "implementation", "design")
CONTROLLER_KEYS = ("type", "k_h", "omega_h")


# ---------------------------------------------------------------- YAML with printed decimals
class PrintedFloat(float):
    """A float that remembers the half-unit of its last printed decimal (for precision: auto)."""

    half_unit: float


def _half_unit(text: str) -> float:
    t = text.strip().lower().lstrip("+-")
    mant, _, exp = t.partition("e")
    decimals = len(mant.split(".", 1)[1]) if "." in mant else 0
    e = int(exp) if exp else 0
    return 0.5 * 10.0 ** (e - decimals)


class _Loader(yaml.SafeLoader):
    """SafeLoader whose numbers carry their printed precision; nothing else is added."""


def _construct_number(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> Any:
    text = loader.construct_scalar(node)
    if node.tag.endswith(":int"):
        base = yaml.SafeLoader.construct_yaml_int(loader, node)
        if isinstance(base, bool):
            return base
        value = PrintedFloat(base)
    else:
        value = PrintedFloat(yaml.SafeLoader.construct_yaml_float(loader, node))
    try:
        value.half_unit = _half_unit(str(text).replace("_", ""))
    except ValueError:
        value.half_unit = 0.0
    return value


# YAML 1.1 reads "1.5e3" as text; engineers write it as a number (as YAML 1.2 does)
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)
_Loader.add_constructor("tag:yaml.org,2002:float", _construct_number)
_Loader.add_constructor("tag:yaml.org,2002:int", _construct_number)


def read_yaml(path: str | os.PathLike) -> Any:
    """Read a YAML file safely; every failure is an :class:`InputError`."""
    src = str(path)
    p = Path(path)
    if not p.exists():
        raise InputError(src, "", "file not found")
    if p.is_dir():
        raise InputError(src, "", "expected a YAML file, got a directory")
    size = p.stat().st_size
    if size > MAX_FILE_BYTES:
        raise InputError(src, "", f"file is {size} bytes; at most {MAX_FILE_BYTES} expected")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(src, "", "expected UTF-8 text (is this a binary file?)") from None
    except OSError as exc:
        raise InputError(src, "", f"cannot read: {exc.strerror}") from None
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "YAML"
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise InputError(src, where, f"invalid YAML syntax ({problem})") from None
    except RecursionError:
        raise InputError(src, "", f"nesting too deep (at most {MAX_NESTING} levels expected)") from None
    _check_depth(data, src)
    return data


def _check_depth(obj: Any, src: str, depth: int = 0, seen: set[int] | None = None) -> None:
    # Containers shared through YAML aliases are visited once, so an alias "bomb" costs nothing.
    if depth > MAX_NESTING:
        raise InputError(src, "", f"nesting too deep (at most {MAX_NESTING} levels expected)")
    if not isinstance(obj, (dict, list)):
        return
    seen = set() if seen is None else seen
    if id(obj) in seen:
        return
    seen.add(id(obj))
    for v in (obj.values() if isinstance(obj, dict) else obj):
        _check_depth(v, src, depth + 1, seen)


# ---------------------------------------------------------------- field validators
def check_keys(mapping: dict, allowed: tuple[str, ...], src: str, where: str) -> None:
    for key in mapping:
        if not isinstance(key, str) or key not in allowed:
            same_case = [a for a in allowed if a.lower() == str(key).lower()]
            hint = same_case or difflib.get_close_matches(str(key), allowed, n=1, cutoff=0.6)
            field = f"{where}.{key}" if where else str(key)
            msg = f"unknown key (did you mean '{hint[0]}'?)" if hint else \
                f"unknown key; expected one of: {', '.join(allowed)}"
            raise InputError(src, field, msg)


def require_mapping(obj: Any, src: str, where: str) -> dict:
    if not isinstance(obj, dict):
        raise InputError(src, where or "top level", f"expected a mapping, got {_kind(obj)}")
    return obj


def _kind(obj: Any) -> str:
    if obj is None:
        return "nothing (empty)"
    if isinstance(obj, bool):
        return "a boolean"
    if isinstance(obj, (int, float)):
        return f"the number {float(obj):g}"
    if isinstance(obj, str):
        return f"the text {obj[:30]!r}"
    if isinstance(obj, list):
        return f"a list of {len(obj)}"
    if isinstance(obj, dict):
        return "a mapping"
    return type(obj).__name__


def as_number(obj: Any, src: str, where: str, *, minimum: float | None = None,
              strict_min: bool = False) -> float:
    if isinstance(obj, bool) or not isinstance(obj, (int, float)):
        raise InputError(src, where, f"expected a number, got {_kind(obj)}")
    x = float(obj)
    if not math.isfinite(x):
        raise InputError(src, where, f"expected a finite number, got {x}")
    if minimum is not None and (x < minimum or (strict_min and x == minimum)):
        rel = ">" if strict_min else ">="
        raise InputError(src, where, f"expected a number {rel} {minimum:g}, got {x:g}")
    return x


def as_matrix(obj: Any, src: str, where: str, *, max_rows: int, max_cols: int) -> tuple[np.ndarray, np.ndarray]:
    """A list of equal-length lists of finite numbers -> (values, half_units)."""
    if not isinstance(obj, list):
        raise InputError(src, where, f"expected a matrix (a list of rows), got {_kind(obj)}")
    if len(obj) == 0:
        raise InputError(src, where, "expected a non-empty matrix")
    if len(obj) > max_rows:
        raise InputError(src, where, f"{len(obj)} rows; at most {max_rows} expected")
    first = obj[0]
    if not isinstance(first, list):
        raise InputError(src, f"{where}[0]", f"expected a row (a list of numbers), got {_kind(first)}")
    ncol = len(first)
    if ncol == 0 or ncol > max_cols:
        raise InputError(src, f"{where}[0]", f"row has {ncol} entries; 1 to {max_cols} expected")
    vals = np.empty((len(obj), ncol))
    half = np.zeros((len(obj), ncol))
    for i, row in enumerate(obj):
        if not isinstance(row, list):
            raise InputError(src, f"{where}[{i}]", f"expected a row (a list of numbers), got {_kind(row)}")
        if len(row) != ncol:
            raise InputError(src, f"{where}[{i}]", f"ragged matrix: row has {len(row)} entries, row 0 has {ncol}")
        for j, v in enumerate(row):
            vals[i, j] = as_number(v, src, f"{where}[{i}][{j}]")
            half[i, j] = getattr(v, "half_unit", 0.0)
    return vals, half


def as_names(obj: Any, count: int, src: str, where: str) -> tuple[str, ...]:
    if not isinstance(obj, list) or not all(isinstance(s, str) and s for s in obj):
        raise InputError(src, where, f"expected a list of {count} channel names, got {_kind(obj)}")
    if len(obj) != count:
        raise InputError(src, where, f"expected {count} names (one per channel), got {len(obj)}")
    if len(set(obj)) != len(obj):
        raise InputError(src, where, "channel names must be distinct")
    return tuple(obj)


def parse_implementation(obj: Any, src: str, where: str = "implementation") -> Implementation:
    m = require_mapping(obj, src, where)
    check_keys(m, IMPL_KEYS, src, where)
    fs = m.get("sample_rate_hz")
    fs_val = None if fs is None else as_number(fs, src, f"{where}.sample_rate_hz", minimum=0, strict_min=True)
    if fs_val is not None and fs_val > 1e9:
        raise InputError(src, f"{where}.sample_rate_hz", f"expected at most 1e9 Hz, got {fs_val:g}")
    delay = m.get("delay_samples")
    d = None if delay is None else as_number(delay, src, f"{where}.delay_samples", minimum=0)
    if d is not None and (d != int(d) or d > 1000):
        raise InputError(src, f"{where}.delay_samples", f"expected a whole number of samples 0..1000, got {d:g}")
    lim = m.get("output_limit")
    limit: tuple[float, ...] | None
    if lim is None:
        limit = None
    elif isinstance(lim, list):
        if not 1 <= len(lim) <= MAX_PORTS:
            raise InputError(src, f"{where}.output_limit", "expected a number or a list, one per channel")
        limit = tuple(as_number(v, src, f"{where}.output_limit[{i}]", minimum=0, strict_min=True)
                      for i, v in enumerate(lim))
    else:
        limit = (as_number(lim, src, f"{where}.output_limit", minimum=0, strict_min=True),)
    return Implementation(sample_rate_hz=fs_val, delay_samples=None if d is None else int(d), output_limit=limit)


# ---------------------------------------------------------------- plant files
def load_plant(path: str | os.PathLike) -> Plant:
    """Load and validate a plant file. Raises :class:`InputError` on any problem."""
    src = str(path)
    data = require_mapping(read_yaml(path), src, "")
    return parse_plant(data, src, base_dir=Path(path).parent)


def parse_plant(data: dict, src: str, base_dir: Path) -> Plant:
    check_keys(data, PLANT_KEYS, src, "")
    if "name" not in data:
        raise InputError(src, "name", "missing required key (the plant's name)")
    name = data["name"]
    if not isinstance(name, (str, int, float)) or isinstance(name, bool) or str(name).strip() == "":
        raise InputError(src, "name", f"expected a non-empty text, got {_kind(name)}")
    name = str(name)
    desc = data.get("description", "") or ""
    if not isinstance(desc, str):
        raise InputError(src, "description", f"expected text, got {_kind(desc)}")
    source_doc = data.get("source", "") or ""
    if not isinstance(source_doc, str):
        raise InputError(src, "source", f"expected text, got {_kind(source_doc)}")
    if "state_space" not in data and "frd" not in data:
        raise InputError(src, "state_space", "missing: a plant needs state_space, frd, or both")

    ss = halfs = None
    if "state_space" in data:
        ss, halfs = _parse_state_space(data["state_space"], src)
    precision = None
    if data.get("precision") is not None:
        if ss is None:
            raise InputError(src, "precision", "applies to state_space matrices, but there is none")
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
            if e["verdict"] not in VERDICTS:
                raise InputError(src, "expect.verdict", f"expected one of {', '.join(VERDICTS)}, got {_kind(e['verdict'])}")
            expect["verdict"] = e["verdict"]
    full_desc = desc if not source_doc else (desc + ("\n" if desc else "") + f"Source: {source_doc}")
    return Plant(name=name, ss=ss, frd=frd, precision=precision, description=full_desc.strip(),
                 inputs=inputs, outputs=outputs, implementation=impl, expect=expect, source_file=src)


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
        raise InputError(src, "frd.file", f"expected a file name, got {_kind(fname)}")
    unit = m.get("frequency_unit", "Hz")
    units = {"hz": 2 * math.pi, "rad/s": 1.0}
    if not isinstance(unit, str) or unit.lower() not in units:
        raise InputError(src, "frd.frequency_unit", f"expected Hz or rad/s, got {_kind(unit)}")
    path = (base_dir / fname)
    from .frd_files import read_frd

    freq, resp = read_frd(path, src)
    omega = freq * units[unit.lower()]
    omega.setflags(write=False)
    resp.setflags(write=False)
    return FrequencyData(omega_rad_s=omega, response=resp, source=str(path))


# ---------------------------------------------------------------- controller files
def load_controller(path: str | os.PathLike) -> Controller:
    """Load and validate a controller file. Raises :class:`InputError` on any problem."""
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
        raise InputError(src, "controller.type", f"expected one of {', '.join(CONTROLLER_TYPES)}, got {_kind(ctype)}{extra}")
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
        raise InputError(src, "name", f"expected text, got {_kind(name)}")
    design = data.get("design") or {}
    if not isinstance(design, dict):
        raise InputError(src, "design", f"expected a mapping, got {_kind(design)}")
    ctrl = Controller(type=ctype, k_h=k_h, omega_h=omega_h, implementation=impl, name=name, extra=dict(design))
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


def check_controller_fits(plant: Plant, ctrl: Controller, ctrl_src: str = "controller") -> None:
    """The controller closes the plant's channels: raise InputError if the sizes do not fit."""
    p, m = plant.shape
    if p != m:
        raise InputError(plant.source_file or plant.name, "state_space",
                         f"a HIGS loop needs a square plant, got {p} outputs x {m} inputs")
    if ctrl.type in ("higs", "cascade_higs") and p != 1:
        raise InputError(ctrl_src, "controller.type", f"{ctrl.type} is SISO but the plant has {p} channels; use multi_higs")
    if ctrl.type == "multi_higs" and len(ctrl.k_h) != p:
        raise InputError(ctrl_src, "controller.k_h", f"expected {p} gains (one per plant channel), got {len(ctrl.k_h)}")


