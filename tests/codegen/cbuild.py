"""Compile generated code with the system C compiler and drive it through ctypes."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from higs_cli.io.atomic import write_text

CFLAGS = ["-std=c11", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-pedantic", "-Werror"]


def cc() -> str:
    path = shutil.which("cc") or shutil.which("gcc")
    if path is None:
        pytest.skip("no C compiler")
    return path


def write(files: dict[str, str], folder: Path) -> Path:
    for name, text in files.items():
        write_text(folder / name, text)
    return folder


def shared_library(folder: Path, prefix: str) -> ctypes.CDLL:
    """``PREFIX.c`` as a shared library, loaded."""
    lib = folder / f"lib{prefix}.so"
    subprocess.run([cc(), *CFLAGS, "-shared", "-fPIC", str(folder / f"{prefix}.c"), "-o", str(lib)],
                   check=True, capture_output=True, text=True)
    return ctypes.CDLL(str(lib))


def harness(folder: Path, prefix: str) -> np.ndarray:
    """Build and run ``PREFIX_loop_test``; its printed trajectory as an array (k, y..., u...)."""
    exe = folder / f"{prefix}_loop_test"
    subprocess.run([cc(), *CFLAGS, str(folder / f"{prefix}.c"), str(folder / f"{prefix}_loop_test.c"), "-o", str(exe)],
                   check=True, capture_output=True, text=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    return np.array([[float(v) for v in line.split()] for line in out.splitlines()])


def state_type(spec):
    """ctypes mirror of ``PREFIX_state`` (same member order and types as the header)."""
    R = ctypes.c_double if spec.real == "double" else ctypes.c_float
    nch, nx, d = spec.n_channels, spec.n_states, spec.delay_samples

    class State(ctypes.Structure):
        _fields_ = [("x_h", R * nx), ("e_prev", R * nch), ("line", (R * nch) * (d + 1)),
                    ("slot", ctypes.c_uint), ("started", ctypes.c_int)]

    return State, R


def drive(lib: ctypes.CDLL, spec, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Step the compiled controller through ``e`` (samples x channels): (u, x_h) per sample."""
    State, R = state_type(spec)
    p = spec.prefix
    getattr(lib, f"{p}_state_size").restype = ctypes.c_size_t
    assert getattr(lib, f"{p}_state_size")() == ctypes.sizeof(State)
    s = State()
    getattr(lib, f"{p}_init")(ctypes.byref(s))
    step = getattr(lib, f"{p}_step")
    nch = spec.n_channels
    dt = np.float64 if spec.real == "double" else np.float32
    ein = (R * nch)()
    uout = (R * nch)()
    U = np.empty((e.shape[0], nch), dt)
    XH = np.empty((e.shape[0], spec.n_states), dt)
    for k in range(e.shape[0]):
        for i in range(nch):
            ein[i] = e[k, i]
        step(ctypes.byref(s), ein, uout)
        U[k] = np.frombuffer(uout, dtype=dt)
        XH[k] = np.frombuffer(s.x_h, dtype=dt)
    return U, XH


def bits(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    return a.view(np.uint64)
