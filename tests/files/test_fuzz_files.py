"""Fuzz: any YAML document either loads or raises InputError (never another exception)."""

from __future__ import annotations

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from higs_cli.errors import InputError
from higs_cli.io.files import load_controller, load_plant

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8))
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=6), inner, max_size=4)),
                      max_leaves=30)
matrix = st.lists(st.lists(st.one_of(st.floats(-1e3, 1e3), scalars), min_size=0, max_size=3), max_size=3)
plant_docs = st.fixed_dictionaries(
    {"name": st.one_of(st.text(max_size=5), scalars)},
    optional={
        "state_space": st.one_of(values, st.fixed_dictionaries({}, optional={"A": matrix, "B": matrix, "C": matrix, "D": matrix})),
        "precision": st.one_of(st.just("auto"), scalars),
        "frd": values, "inputs": values, "outputs": values, "implementation": values,
        "expect": values, "descrption": values,
    })
controller_docs = st.fixed_dictionaries(
    {},
    optional={
        "controller": st.one_of(values, st.fixed_dictionaries({}, optional={
            "type": st.sampled_from(["higs", "multi_higs", "cascade_higs", "x"]),
            "k_h": st.one_of(values, st.lists(st.floats(-2, 2), max_size=3)),
            "omega_h": st.one_of(values, st.lists(st.floats(-2, 2), max_size=3))})),
        "implementation": values, "name": values,
    })


FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def load_or_input_error(tmp_path, doc, loader):
    """Write ``doc`` as YAML and load it: the result, or None after a one-line InputError."""
    path = tmp_path / "doc.yaml"
    path.write_text(yaml.safe_dump(doc, allow_unicode=True))
    try:
        return loader(path)
    except InputError as exc:
        assert "\n" not in str(exc) and str(path) in str(exc)
        return None


@FUZZ
@given(doc=st.one_of(plant_docs, values))
def test_plant_loader_raises_only_input_errors(tmp_path, doc):
    plant = load_or_input_error(tmp_path, doc, load_plant)
    assert plant is None or plant.ss is not None or plant.frd is not None


@FUZZ
@given(doc=st.one_of(controller_docs, values))
def test_controller_loader_raises_only_input_errors(tmp_path, doc):
    ctrl = load_or_input_error(tmp_path, doc, load_controller)
    assert ctrl is None or (len(ctrl.k_h) == len(ctrl.omega_h) and all(k > 0 for k in ctrl.k_h))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(doc=st.one_of(plant_docs, values))
def test_certify_cli_on_garbage_exits_2_with_one_line(tmp_path, doc):
    from typer.testing import CliRunner

    from higs_cli.cli.app import app

    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(doc, allow_unicode=True))
    res = CliRunner().invoke(app, ["certify", str(path)])
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    assert res.exit_code in (0, 1, 2)
    if res.exit_code == 2:
        err = [ln for ln in (res.stderr or res.output).splitlines() if ln.strip()]
        assert len(err) == 1 and err[0].startswith("higs: ") and "Traceback" not in res.output
