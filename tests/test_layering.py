"""The package's own imports hold its layering.

Layers, bottom to top (a module may import its own layer and the layers below, never above):

0. **base** - ``errors``, ``verdicts``, ``display``, ``numbers`` (number formatting), ``data``
   (bundled files): no numerics, no package imports beyond this layer.
1. **lti** - LTI systems: the ``StateSpace`` / ``FrequencyData`` types and the algorithms on them.
2. **model** - ``plant`` (the plant record: LTI parts, precision, implementation, expect) and
   ``controller``.
3. **io** - file formats and I/O helpers over the model types: plant/controller/FRD/CSV loaders,
   atomic writers, names from files made safe, JSON conversion, memory and time budgets. The
   numerical cores use these helpers (a budget, a name in a C comment), so io sits below them; it
   never imports a core type (``make_scenario``, which builds a ``Scenario``, is in ``sim``).
4. **cores** - the numerics: ``ni``, ``sim``, ``freq``, ``loop``, ``synthesis``, ``fit``, ``codegen``.
   They import each other without a cycle (ni, sim < loop < family < synthesis < fit; freq < synthesis; sim <
   codegen).
5. **api** - ``higs_cli.api`` and the package's ``__init__`` (the public names).
6. **shell** - ``report`` (Markdown/HTML/PNG writers) and ``batch`` (many plants, worker processes).
7. **cli** - the ``higs`` command (``cli``, ``__main__``); the only layer that uses the terminal
   libraries (rich, typer).

The test parses every module of the INSTALLED package with ``ast``. Every import counts, at any
depth (function-local ones too), and so does a string constant that names a module of the package
exactly (``importlib.import_module`` targets and the lazy-import table of ``__init__``). A module's
unit is its subpackage (``higs_cli.sim.engine`` -> ``sim``) or, at the top level, the module itself
(``plant``, ``api``; the package ``__init__`` is ``higs_cli``). Checked: no import from a lower layer
to a higher one, no import cycle between units, no import cycle among the modules of one unit.
"""

from __future__ import annotations

import ast
from pathlib import Path

import higs_cli

PACKAGE = Path(higs_cli.__file__).resolve().parent
ROOT = PACKAGE.name  # "higs_cli"

LAYERS = {
    "base": ("errors", "verdicts", "display", "numbers", "data"),
    "lti": ("lti",),
    "model": ("plant", "controller"),
    "io": ("io",),
    "cores": ("ni", "sim", "freq", "loop", "family", "synthesis", "fit", "codegen"),
    "api": ("api", ROOT),
    "shell": ("report", "batch"),
    "cli": ("cli", "__main__"),
}
LAYER_OF = {unit: i for i, units in enumerate(LAYERS.values()) for unit in units}
LAYER_NAMES = list(LAYERS)
TERMINAL = ("rich", "typer")  # terminal output: the cli layer only

# Imports another part of the work removes; each entry says by what. An entry that no longer
# matches fails the test: delete it then.
PENDING_UNIT_EDGES: dict[tuple[str, str], str] = {}
PENDING_MODULE_CYCLES = {
    frozenset({"synthesis.budget", "synthesis.core"}):
        "move synthesis.core.open_loop_metrics (it uses only sim, lti and plant) to sim.metrics",
}


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def unit(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ROOT


def _target(name: str) -> str | None:
    """The package module that importing ``name`` loads (``higs_cli.sim.Scenario`` -> ``higs_cli.sim``)."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def imports(module: str) -> list[tuple[str, int]]:
    """(imported package module, line) for every import in ``module``, at any depth."""
    path = MODULES[module]
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    names: list[tuple[str, int]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            names += [(f"{mod}.{a.name}", node.lineno) for a in node.names]
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in MODULES:
            names.append((node.value, node.lineno))
    out = []
    for name, line in names:
        t = _target(name) if name.split(".")[0] == ROOT else None
        if t is not None and t != module:
            out.append((t, line))
    return out


GRAPH = {m: imports(m) for m in MODULES}


def external_imports(module: str) -> set[str]:
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            out.add(node.module.split(".")[0])
    return out


def cycles(edges: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components with more than one node (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[frozenset[str]] = []
    for root in edges:
        if root in index:
            continue
        work = [(root, iter(sorted(edges.get(root, ()))))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, it = work[-1]
            nxt = next(it, None)
            if nxt is not None:
                if nxt not in index:
                    index[nxt] = low[nxt] = len(index)
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(sorted(edges.get(nxt, ())))))
                elif nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                comp = set()
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.add(w)
                    if w == node:
                        break
                if len(comp) > 1:
                    found.append(frozenset(comp))
    return found


def _short(module: str) -> str:
    return module.partition(".")[2] or module


def test_the_scan_reads_the_installed_package():
    assert "higs_cli.verdicts" in MODULES and "higs_cli.cli.app" in MODULES and len(MODULES) > 100
    # function-local imports are seen (the cli imports its commands' cores inside the commands)
    assert any(t == "higs_cli.ni" for t, _ in GRAPH["higs_cli.cli.commands.certify"])
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [frozenset("abc")]


def test_every_unit_has_a_layer():
    assert {unit(m) for m in MODULES} <= set(LAYER_OF), sorted({unit(m) for m in MODULES} - set(LAYER_OF))


def _unit_edges() -> set[tuple[str, str]]:
    return {(unit(m), unit(t)) for m, out in GRAPH.items() for t, _ in out if unit(t) != unit(m)}


def test_pending_entries_still_exist():
    stale = [f"{e}: {why}" for e, why in PENDING_UNIT_EDGES.items() if e not in _unit_edges()]
    assert not stale, "these imports are gone: delete them from PENDING_UNIT_EDGES:\n" + "\n".join(stale)


def test_no_import_runs_up_a_layer():
    bad = [f"{MODULES[m].relative_to(PACKAGE.parent)}:{line}: {_short(m)} ({LAYER_NAMES[LAYER_OF[unit(m)]]}) "
           f"imports {_short(t)} ({LAYER_NAMES[LAYER_OF[unit(t)]]})"
           for m, edges in GRAPH.items() for t, line in edges
           if LAYER_OF[unit(t)] > LAYER_OF[unit(m)] and (unit(m), unit(t)) not in PENDING_UNIT_EDGES]
    assert not bad, "imports from a lower layer to a higher one:\n" + "\n".join(sorted(set(bad)))



def test_no_import_cycle_between_packages():
    edges: dict[str, set[str]] = {}
    for a, b in _unit_edges() - set(PENDING_UNIT_EDGES):
        edges.setdefault(a, set()).add(b)
    found = [sorted(c) for c in cycles(edges)]
    assert not found, f"import cycles between packages: {found}"


def test_no_import_cycle_inside_a_package():
    edges = {m: {t for t, _ in out} for m, out in GRAPH.items()}
    found = {frozenset(_short(m) for m in c) for c in cycles(edges) if len({unit(m) for m in c}) == 1}
    stale = [f"{sorted(c)}: {why}" for c, why in PENDING_MODULE_CYCLES.items() if c not in found]
    assert not stale, "these cycles are gone: delete them from PENDING_MODULE_CYCLES:\n" + "\n".join(stale)
    new = [sorted(c) for c in found - set(PENDING_MODULE_CYCLES)]
    assert not new, f"import cycles among the modules of one package: {new}"


def test_terminal_libraries_only_in_the_cli():
    bad = sorted(f"{_short(m)} imports {lib}" for m in MODULES if LAYER_NAMES[LAYER_OF[unit(m)]] != "cli"
                 for lib in external_imports(m) & set(TERMINAL))
    assert not bad, bad
