"""One spelling of every verdict and guarantee: :mod:`higs_cli.verdicts`.

The scan parses every module of the INSTALLED package with ``ast`` and fails on a string constant
equal to a verdict, pole class or guarantee value anywhere outside ``higs_cli/verdicts.py``.
Field names are not verdicts: a key of a dict display that also has keys which are no verdict
values (a JSON record such as ``{"verdict": ..., "undecided": [...]}``), a subscript index
(``core["undecided"]``) and the attribute name of ``getattr``/``hasattr`` are skipped. A dict
keyed only by verdict values (a style table) is a verdict table and is flagged. Docstrings are text
and never equal a bare value, so prose that names a verdict is not flagged.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest

import higs_cli
from higs_cli.verdicts import (
    NI_VERDICTS,
    NO_NI_PLANT,
    POSITIVE,
    FamilyVerdict,
    Guarantee,
    LoopVerdict,
    PoleClass,
    Verdict,
    is_ni,
    is_positive,
    join_guarantees,
    primary_guarantee,
)

PACKAGE = Path(higs_cli.__file__).resolve().parent
HOME = PACKAGE / "verdicts.py"
# "none" is also the ordinary word for "no limit" / "no form" in unrelated places (codegen, invariants)
COMMON_WORDS = {Guarantee.NONE.value}
VALUES = {m.value for e in (Verdict, LoopVerdict, FamilyVerdict, PoleClass, Guarantee) for m in e} - COMMON_WORDS


def _field_name_constants(tree: ast.AST) -> set[int]:
    """ids of the string constants that are field names (see the module docstring)."""
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            keys = [k for k in node.keys if isinstance(k, ast.Constant) and isinstance(k.value, str)]
            if any(k.value not in VALUES for k in keys) or len(keys) < len(node.keys):
                skip.update(id(k) for k in keys)
        elif isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Constant):
            skip.add(id(node.slice))
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
              and node.func.id in ("getattr", "hasattr", "setattr") and len(node.args) >= 2):
            skip.add(id(node.args[1]))
    return skip


def verdict_literals(path: Path, root: Path = PACKAGE.parent) -> list[str]:
    """``file:line: 'value'`` for each verdict-valued string constant of one module."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    skip = _field_name_constants(tree)
    return [f"{path.relative_to(root)}:{n.lineno}: {n.value!r}" for n in ast.walk(tree)
            if isinstance(n, ast.Constant) and isinstance(n.value, str) and n.value in VALUES and id(n) not in skip]


def test_the_scan_sees_the_installed_package_and_flags_what_it_should(tmp_path):
    modules = list(PACKAGE.rglob("*.py"))
    assert HOME in modules and len(modules) > 100  # the wheel, every subpackage
    probe = tmp_path / "probe.py"
    probe.write_text('STYLE = {"ni": "green", "not_ni": "red"}\n'            # a verdict table: flagged (2)
                     'ok = v in ("strictly_ni", "ni")\n'                      # a second spelling: flagged (2)
                     'rec = {"verdict": v, "undecided": []}\n'                # a JSON record's field: not flagged
                     'n = core["undecided"]\n'                                 # a field read: not flagged
                     'u = getattr(res, "undecided", ())\n'                     # an attribute name: not flagged
                     'g = "theorem"\n'                                          # a guarantee: flagged
                     'limit = "none"\n')                                        # the common word: not flagged
    found = verdict_literals(probe, tmp_path)
    assert [f.split(": ", 1)[1] for f in found].count("'ni'") == 2 and len(found) == 5, found


def test_verdict_strings_appear_only_in_the_verdicts_module():
    found = [hit for p in sorted(PACKAGE.rglob("*.py")) if p != HOME for hit in verdict_literals(p)]
    assert not found, "verdict/guarantee values spelled outside higs_cli/verdicts.py:\n" + "\n".join(found)


def test_members_are_their_strings():
    # JSON, plant files (`expect: {verdict: ni}`) and old comparisons keep working with plain strings
    assert Verdict.NI == "ni" and {Verdict.NI: 1}["ni"] == 1 and f"{Verdict.NOT_NI}" == "not_ni"
    assert json.dumps({"verdict": LoopVerdict.NOT_CERTIFIED}) == '{"verdict": "not_certified"}'
    assert type(str(Verdict.UNDECIDED)) is str
    assert repr(Verdict.NI) == "'ni'" and repr(PoleClass.DAMPED) == "'damped'"  # a REPL or a doctest shows the string
    assert [v.value for v in Verdict] == ["strictly_ni", "ni", "ni_within_precision", "undecided", "not_ni"]


def test_the_positive_set_is_the_exit_code_rule():
    # docs: exit 0 for ni / strictly_ni and a certified loop; 1 for every other verdict
    assert NI_VERDICTS == {"strictly_ni", "ni"}
    assert POSITIVE == {"strictly_ni", "ni", "certified"}
    assert [v for v in Verdict if is_positive(v)] == [Verdict.STRICTLY_NI, Verdict.NI]
    assert [v for v in LoopVerdict if is_positive(v)] == [LoopVerdict.CERTIFIED]
    assert [v for v in FamilyVerdict if is_positive(v)] == [FamilyVerdict.CERTIFIED]
    assert is_ni("ni") and not is_ni("ni_within_precision") and not is_ni("certified")
    # the verdicts where no NI plant is certified at all; ni_within_precision certifies a nearby one
    assert NO_NI_PLANT == set(Verdict) - NI_VERDICTS - {Verdict.NI_WITHIN_PRECISION}


def test_guarantee_keys_join_and_split():
    key = join_guarantees(Guarantee.FITTED_MODEL, Guarantee.LOOP_DISCRETE)
    assert key == "fitted_model+loop_discrete" and primary_guarantee(key) == Guarantee.FITTED_MODEL
    assert primary_guarantee(Guarantee.THEOREM) == "theorem"
    assert Guarantee.of_loop("continuous") is Guarantee.LOOP_CONTINUOUS
    with pytest.raises(ValueError):
        Guarantee.of_loop("hybrid")


def test_every_guarantee_a_design_can_carry_has_its_text():
    from higs_cli.synthesis.result import GUARANTEES

    assert set(Guarantee) <= set(GUARANTEES)
    assert all(primary_guarantee(k) in set(Guarantee) for k in GUARANTEES)


def test_the_verdicts_module_imports_nothing_of_the_package():
    tree = ast.parse(HOME.read_text(encoding="utf-8"))
    mods = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    mods += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert set(mods) <= {"__future__", "enum"}, mods
