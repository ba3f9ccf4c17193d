"""One definition of the sampled HIGS step and of its constants; one generic back end for every shape.

The step (integrate, then project) is written once in the engine (higs_cli.sim.kernels), plus the
C emitter of ``higs codegen`` and its Python reference; the generated accelerators import it.
The product T * omega_h is formed in one place under one name (higs_cli.sim.sampled.t_omega_h).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np

import higs_cli

PKG = Path(higs_cli.__file__).parent
# the published yardstick's own loop (``higs bench`` quotes ratios to it; it projects onto k e_k)
YARDSTICK = PKG / "sim" / "yardstick.py"
# the clip of the projection, in each style it has been written: compare-selects on cand and hi,
# nested min/max, numpy's clip between 0 and the bound
PROJECTION = re.compile(r"cand\s*>\s*hi|min\(\s*max\(|np\.clip\([^)]*np\.minimum\(\s*0")
INTEGRATE = re.compile(r"\+\s*\w*(tom|TOM|Tom|TOm|t_omega_h)\w*\s*(\[[^\]]*\])?\s*\*")
T_OMEGA = re.compile(r"\b(T|Ts|dt|sample_period\([^)]*\))\s*\*\s*[\w.(]*omega_h|omega_h[\w.\[\]()]*\s*/\s*(fs|rate|sample_rate\w*)\b")


class _NoStrings(ast.NodeTransformer):
    def visit_Constant(self, node):
        return ast.Constant("") if isinstance(node.value, str) else node

    def visit_JoinedStr(self, node):
        return ast.Constant("")


def _code(path: Path, strings: bool) -> str:
    """The module's code without comments and docstrings (``strings=False``: without any string)."""
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                and isinstance(body[0].value, ast.Constant) and isinstance(body[0].value.value, str):
            body[0] = ast.Pass()
    return ast.unparse(tree if strings else _NoStrings().visit(tree))


def _files(*packages):
    return [p for pkg in packages for p in sorted((PKG / pkg).glob("*.py")) if p != YARDSTICK]


def _count(pattern, files, strings=True):
    found = {str(p.relative_to(PKG)): len(pattern.findall(_code(p, strings))) for p in files}
    return {k: v for k, v in found.items() if v}


def test_the_step_is_written_once_in_the_engine_plus_the_c_emitter_and_its_reference():
    # the C emitter writes the update of a channel loop and both cascade stages; the engine's
    # generated accelerators import integrate_project instead of writing it; emit_c also states
    # the update in the header comment of the generated C
    files = _files("sim", "codegen")
    assert _count(PROJECTION, files) == {"sim/sampled.py": 1, "codegen/emit_c.py": 2, "codegen/reference.py": 1}
    assert _count(INTEGRATE, files) == {"sim/kernels.py": 1, "codegen/emit_c.py": 4, "codegen/reference.py": 3}


def test_t_omega_h_is_formed_in_one_place():
    # T * omega_h (or omega_h / rate) in code, anywhere in the package: only higs_cli.sim.sampled
    assert _count(T_OMEGA, sorted(PKG.rglob("*.py")), strings=False) == {"sim/sampled.py": 1}
    # one name in the engine: t_omega_h (TOM: the per-lane rows of the sweep)
    assert not any(re.search(r"\b(Tom|TOm|tom)\b", _code(p, True)) for p in _files("sim"))


def test_sweep_spec_and_engine_share_the_rounded_constants(mems_plant, paper_controller):
    from higs_cli.codegen import controller_spec, loop_spec
    from higs_cli.plant import Implementation
    from higs_cli.sim.sampled import sampled_loop
    from higs_cli.sim.scenarios import Scenario

    imp = Implementation(80000.0)
    loop = sampled_loop(mems_plant.ss, paper_controller, Scenario(), imp)
    spec = controller_spec(paper_controller, imp, prefix="m")
    lspec = loop_spec(mems_plant, spec, Scenario())
    assert np.array_equal(np.array(spec.tom), loop.t_omega_h)
    assert np.array_equal(lspec.Ad, loop.Ad) and np.array_equal(lspec.Bd, loop.Bd)
    # and the one rounding: T = 1/rate, then one product (not omega_h / rate)
    assert np.array_equal(loop.t_omega_h, (1.0 / 80000.0) * np.asarray(paper_controller.omega_h))


def test_a_new_plant_shape_compiles_nothing():
    """The generic kernels serve every shape: a never-seen 5-state, 3-channel loop and its sweep
    run without one numba compilation (numba's documented event API)."""
    from numba.core import event

    from higs_cli.controller import Controller
    from higs_cli.plant import Implementation, StateSpace
    from higs_cli.sim import kernels  # noqa: F401 - compiled (or loaded) at import, before the recorder
    from higs_cli.sim.batch import sweep
    from higs_cli.sim.discrete import simulate_discrete
    from higs_cli.sim.scenarios import Scenario

    rng = np.random.default_rng(5)
    A = -np.diag(rng.uniform(50, 500, 5))
    ss = StateSpace(A, rng.uniform(0.5, 1, (5, 3)), rng.uniform(0.5, 1, (3, 5)) / 5, np.zeros((3, 3)))
    ctrl = Controller("multi_higs", (0.1, 0.1, 0.1), (50.0, 60.0, 70.0))
    sc, imp = Scenario(kind="pulse", duration_s=0.02), Implementation(10000.0, delay_samples=1)
    with event.install_recorder("numba:compile") as rec:
        tr = simulate_discrete(ss, ctrl, sc, imp)
        res = sweep(ss, "multi_higs", np.full((9, 3), 0.1), np.full((9, 3), 60.0), sc, imp)
    assert [e for _, e in rec.buffer if e.is_start] == []
    assert tr.t.size == 201 and not res.diverged.any()
