"""The public Python API (``import higs_cli``): documented, lazy, and agreeing with the file-based path."""

from __future__ import annotations

import inspect
import json
import re
import subprocess
import sys
import types

import numpy as np
import pytest

import higs_cli
from higs_cli.errors import ArgumentError, HigsError, InputError
from tests.conftest import PLANTS

HEAVY = ("numpy", "scipy", "cvxpy", "matplotlib", "numba", "dask")


# ---------------------------------------------------------------- numpydoc
def _section(doc: str, title: str) -> str | None:
    """The body of a numpydoc section (``Title`` underlined with dashes), or None."""
    m = re.search(rf"^\s*{title}\s*\n\s*-{{{len(title)}}}\s*\n(.*?)(?=^\s*\w[\w ]*\n\s*-{{3,}}\s*$|\Z)",
                  doc, re.S | re.M)
    return m.group(1) if m else None


def _documented_names(body: str) -> set[str]:
    names = set()
    for line in body.splitlines():
        if line and not line[0].isspace():  # getdoc dedents: names at column 0, descriptions indented
            head = line.split(" : ")[0]
            names.update(n.strip().lstrip("*") for n in head.split(","))
    return names


def _public_callables():
    for name in higs_cli.__all__:
        obj = getattr(higs_cli, name)
        if inspect.isfunction(obj):
            yield name, obj
        elif inspect.isclass(obj) and not issubclass(obj, BaseException):
            for meth in ("from_matrices", "from_control", "from_scipy"):
                if meth in vars(obj):
                    yield f"{name}.{meth}", getattr(obj, meth)


@pytest.mark.parametrize("name, fn", list(_public_callables()), ids=lambda v: v if isinstance(v, str) else "")
def test_public_function_has_numpydoc(name, fn):
    doc = inspect.getdoc(fn)
    assert doc and doc.splitlines()[0].strip().endswith("."), f"{name}: a one-line summary is missing"
    params = [p for p in inspect.signature(fn).parameters.values() if p.name not in ("self", "cls")]
    if params:
        body = _section(doc, "Parameters")
        assert body is not None, f"{name}: no Parameters section"
        missing = {p.name for p in params} - _documented_names(body)
        assert not missing, f"{name}: parameters not documented: {sorted(missing)}"
    ret = inspect.signature(fn).return_annotation
    if ret not in (None, "None", inspect.Signature.empty):
        assert _section(doc, "Returns") is not None, f"{name}: no Returns section"


@pytest.mark.parametrize("name", [n for n in higs_cli.__all__ if inspect.isclass(getattr(higs_cli, n))])
def test_public_class_has_numpydoc(name):
    cls = getattr(higs_cli, name)
    doc = inspect.getdoc(cls)
    assert doc and len(doc.splitlines()[0]) > 10, f"{name}: no summary line"
    if issubclass(cls, BaseException) and "__init__" not in vars(cls):
        return  # raised, not built by users
    assert _section(doc, "Parameters") is not None or _section(doc, "Attributes") is not None, \
        f"{name}: no Parameters or Attributes section"


def test_section_parser_finds_what_is_there():
    # the checker itself: a documented and an undocumented function
    def good(a, b):
        """Do it.

        Parameters
        ----------
        a, b : int
            Numbers.

        Returns
        -------
        int
        """

    body = _section(inspect.getdoc(good), "Parameters")
    assert _documented_names(body) == {"a", "b"}
    assert _section(inspect.getdoc(good), "Returns") is not None
    assert _section("Do it.", "Parameters") is None


# ---------------------------------------------------------------- lazy import
def test_import_higs_loads_no_numerical_library():
    code = ("import sys, higs_cli; names = list(higs_cli.__all__); dir(higs_cli); "
            f"print([m for m in {HEAVY!r} if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_every_public_name_resolves_and_dir_lists_it():
    for name in higs_cli.__all__:
        assert getattr(higs_cli, name) is not None
    assert set(higs_cli.__all__) <= set(dir(higs_cli))
    assert higs_cli.__version__ in higs_cli.__doc__ or isinstance(higs_cli.__version__, str)


def test_missing_module_is_an_attribute_error(monkeypatch):
    monkeypatch.setitem(higs_cli._LAZY, "ghost", ("higs_cli.no_such_module", "ghost"))
    with pytest.raises(AttributeError):
        _ = higs_cli.ghost
    assert not hasattr(higs_cli, "ghost")
    assert not hasattr(higs_cli, "no_such_package")
    assert higs_cli.ni.certify is not None  # subpackages resolve too


def test_a_subpackage_resolves_by_attribute_in_a_fresh_interpreter():
    """Without an earlier import of it (other tests import higs_cli.ni, which hides a wrong look-up)."""
    code = "import higs_cli; print(higs_cli.codegen.__name__); print(hasattr(higs_cli, 'nope'))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.split() == ["higs_cli.codegen", "False"], out.stderr


# ---------------------------------------------------------------- documented calls
def _matrices(stem: str):
    p = higs_cli.load_plant(PLANTS / f"{stem}.yaml")
    return p, p.ss.A.tolist(), p.ss.B.tolist(), p.ss.C.tolist()


@pytest.mark.parametrize("stem", ["chain2_collocated", "noncollocated_chain2"])
def test_from_matrices_certifies_like_the_yaml(stem):
    """Same matrices, two entry points: the verdict is the library's expected one (its own
    independent dense sweep fixed it), through the file and through ``from_matrices``."""
    yaml_plant, A, B, C = _matrices(stem)
    p = higs_cli.Plant.from_matrices(A, B, C, name=stem)
    assert p.ss == yaml_plant.ss                     # D omitted -> zeros, as in the file
    v_api = higs_cli.certify(p).verdict
    assert v_api == higs_cli.certify(yaml_plant).verdict == yaml_plant.expect["verdict"]
    assert higs_cli.certify(higs_cli.StateSpace(A, B, C)).verdict == v_api
    assert higs_cli.certify(str(PLANTS / f"{stem}.yaml")).verdict == v_api


def test_state_space_d_optional_and_sizes_named():
    ss = higs_cli.StateSpace([[-1.0]], [[1.0, 2.0]], [[1.0], [0.0], [3.0]])
    assert ss.D.shape == (3, 2) and not ss.D.any()
    with pytest.raises(ArgumentError, match="argument C: expected 1 columns"):
        higs_cli.StateSpace([[-1.0]], [[1.0]], [[1.0, 2.0]])
    with pytest.raises(ArgumentError, match="argument D"):
        higs_cli.StateSpace([[-1.0]], [[1.0]], [[1.0]], [[0.0, 0.0]])


def test_equality_is_array_aware():
    a = higs_cli.load_plant(PLANTS / "chain2_collocated.yaml")
    b = higs_cli.load_plant(PLANTS / "chain2_collocated.yaml")
    assert a == b and a.ss == b.ss and not (a != b)
    A = a.ss.A.copy()
    A[2, 2] += 1e-12
    assert higs_cli.StateSpace(A, a.ss.B, a.ss.C) != a.ss
    assert higs_cli.StateSpace(a.ss.A[:2, :2], a.ss.B[:2], a.ss.C[:, :2]) != a.ss   # other shape: False, no error
    assert a.ss != "not a model"
    with pytest.raises(TypeError):
        hash(a.ss)  # the arrays can change: no hash rather than a wrong one
    with pytest.raises(TypeError):
        hash(a)


def test_repr_and_html_are_short_and_carry_the_verdict():
    p = higs_cli.load_plant(PLANTS / "chain2_collocated.yaml")
    r = higs_cli.certify(p)
    text = repr(r)
    assert text.startswith("CertifyResult(") and "verdict='strictly_ni'" in text
    assert len(text.splitlines()) <= 20 and max(map(len, text.splitlines())) < 140
    html = r._repr_html_()
    assert html.startswith("<table>") and "strictly_ni" in html and "<script" not in html
    assert "chain2_collocated" in repr(p) and "n_states=4" in repr(p.ss)
    from higs_cli.io.serialize import to_jsonable

    assert json.loads(json.dumps(to_jsonable(r.to_dict())))["verdict"] == "strictly_ni"


def test_html_escapes_text():
    p = higs_cli.Plant.from_matrices([[-1.0]], [[1.0]], [[1.0]], name="<b>x</b>")
    assert "<b>x</b>" not in p._repr_html_() and "&lt;b&gt;" in p._repr_html_()


def test_design_with_fixed_omega_h_respects_the_published_bound():
    """The largest equal MEMS gain is 1/lambda_max(sym G(0)) = 0.96996 (docs/theory.md §8)."""
    r = higs_cli.design("mems_2dof", omega_h=(11516.0, 11560.0))
    assert r.controller.type == "multi_higs" and r.controller.omega_h == (11516.0, 11560.0)
    assert all(0 < k < 0.96996 for k in r.controller.k_h)
    assert "DesignResult(" in repr(r)


def test_simulate_api_equals_the_core_call(mems_plant, paper_controller):
    from higs_cli.sim.engine import simulate as core_simulate
    from higs_cli.sim.scenarios import Scenario

    r = higs_cli.simulate("mems_2dof", "mems_2dof_paper", "pulse", duration=0.02)
    ref = core_simulate(mems_plant, paper_controller, Scenario(kind="pulse", duration_s=0.02))
    assert np.array_equal(r.closed_loop.y, ref.closed_loop.y)
    assert r.engine == "discrete" and "SimResult(" in repr(r)


def test_describing_function_reaches_the_clegg_limit():
    # closed-form limit: |D| w / omega_h -> |1 + 4j/pi| = 1.6195, phase -38.146 deg
    w = np.array([1e6])
    d = higs_cli.describing_function(1.0, 10.0, w)[0]
    assert abs(abs(d) * w[0] / 10.0 - np.hypot(1.0, 4 / np.pi)) < 1e-4
    assert abs(np.degrees(np.angle(d)) - (np.degrees(np.arctan(4 / np.pi)) - 90)) < 1e-3
    assert abs(higs_cli.describing_function(0.5, 10.0, [1e-6])[0] - 0.5) < 1e-6   # D -> k_h at DC


# ---------------------------------------------------------------- errors name arguments, not options
def test_core_errors_name_the_argument_never_a_flag():
    assert issubclass(HigsError, ValueError) and issubclass(ArgumentError, InputError)
    with pytest.raises(ArgumentError) as e1:
        higs_cli.design("mems_2dof", margin=-1.0)
    with pytest.raises(ArgumentError) as e2:
        higs_cli.simulate("mems_2dof", "mems_2dof_paper", engine="warp")
    with pytest.raises(ArgumentError) as e3:
        higs_cli.design("mems_2dof", not_an_option=1)
    with pytest.raises(ArgumentError) as e4:
        higs_cli.describing_function(-1.0, 10.0, [1.0])
    for exc, arg in ((e1, "margin"), (e2, "engine"), (e3, "not_an_option"), (e4, "k_h")):
        msg = str(exc.value)
        assert f"argument {arg}:" in msg and "--" not in msg and "command line" not in msg


def test_cli_translates_arguments_to_the_options_typed():
    from typer.testing import CliRunner

    from higs_cli.cli.app import app

    runner = CliRunner()
    for args, option in ((["design", "mems_2dof", "--margin", "-1"], "--margin"),
                         (["design", "mems_2dof", "--max-dc-gain-increase", "1"], "--max-dc-gain-increase"),
                         (["design", "mems_2dof", "--refine", "11"], "--refine"),
                         (["simulate", "mems_2dof", "--controller", "mems_2dof_paper", "--engine", "warp"], "--engine"),
                         (["simulate", "mems_2dof", "--controller", "mems_2dof_paper", "--scenario", "step",
                           "--duty", "0.3"], "--duty")):
        res = runner.invoke(app, args)
        assert res.exit_code == 2, res.output
        out = res.output.strip()
        assert out.count("\n") == 0 and f"command line: {option}:" in out and "argument" not in out, out


def test_error_message_without_a_matching_option_keeps_the_argument():
    from higs_cli.cli.commands.common import error_message

    exc = ArgumentError("output_dt", "a positive output sample period expected")
    assert error_message(exc, {"duration": "--duration"}) == str(exc)
    assert error_message(ArgumentError("duration", "x"), {"duration": "--duration"}) == "command line: --duration: x"


def test_frequency_response_api_is_the_df_closed_loop():
    """One frequency by hand: (I - G D)^-1 G with G from the model and D = diag of the closed-form DF."""
    r = higs_cli.frequency_response("mems_2dof", "mems_2dof_paper", engine="continuous", points=200)
    model = next(x for x in r.responses if x.source == "model")
    k = len(model.omega_rad_s) // 2
    w = model.omega_rad_s[k]
    plant, ctrl = higs_cli.load_plant("mems_2dof"), higs_cli.load_controller("mems_2dof_paper")
    G = freqresp_at(plant.ss, w)
    D = np.diag([higs_cli.describing_function(kh, wh, [w])[0] for kh, wh in zip(ctrl.k_h, ctrl.omega_h)])
    T = np.linalg.solve(np.eye(2) - G @ D, G)
    assert np.max(np.abs(model.closed_loop[k] - T)) < 1e-9 * np.max(np.abs(T))
    assert "FreqResult(" in repr(r)


def freqresp_at(ss, w):
    # plain resolvent at one frequency, away from the poles: an independent evaluation of G(jw)
    return ss.C @ np.linalg.solve(1j * w * np.eye(ss.n_states) - ss.A, ss.B) + ss.D


# ---------------------------------------------------------------- one front door: the API and the commands agree
def test_design_is_a_plain_function_whatever_was_imported():
    """The API function and the core package have different names (higs_cli.synthesis), so no import rebinds either."""
    import higs_cli.synthesis.core  # noqa: F401 - the core package, imported first
    from higs_cli.synthesis import DesignOptions, design_controller

    assert inspect.isfunction(higs_cli.design) and higs_cli.design is higs_cli.api.design
    assert DesignOptions is higs_cli.DesignOptions and design_controller is not higs_cli.design
    assert type(sys.modules["higs_cli"]) is types.ModuleType  # the package is not re-classed


def _cli_json(tmp_path, *args):
    from typer.testing import CliRunner

    from higs_cli.cli.app import app

    path = tmp_path / "out.json"
    res = CliRunner().invoke(app, [*map(str, args), "--json", str(path)])
    assert res.exit_code in (0, 1), res.output
    return json.loads(path.read_text())


def test_api_and_commands_give_the_same_numbers(tmp_path):
    # frequency response: the same default engine (discrete: the files give 80 kHz)
    api_fr = higs_cli.frequency_response("mems_2dof", "mems_2dof_paper")
    cli_fr = _cli_json(tmp_path, "freq", "mems_2dof", "--controller", "mems_2dof_paper")
    assert api_fr.df_kind == cli_fr["df_kind"]
    assert [p.reduction_db for r in api_fr.responses for p in r.peaks] == \
        [p["reduction_db"] for r in cli_fr["responses"] for p in r["peaks"]]
    # simulate: the same chirp (its end frequency from the plant's modes, not a fixed 1 kHz)
    api_sim = higs_cli.simulate("mems_2dof", "mems_2dof_paper", "chirp", duration=0.02)
    cli_sim = _cli_json(tmp_path, "simulate", "mems_2dof", "--controller", "mems_2dof_paper", "--scenario", "chirp",
                        "--duration", "0.02")
    top = max(abs(np.linalg.eigvals(higs_cli.load_plant("mems_2dof").ss.A))) / (2 * np.pi)
    assert api_sim.scenario.f1_hz == cli_sim["scenario"]["f1_hz"] == pytest.approx(min(1.5 * top, 80000 / 4))
    assert [m.iae for m in api_sim.metrics["closed_loop"]] == [m["iae"] for m in cli_sim["metrics"]["closed_loop"]]
    # design: the same controller, implementation included (delay 0, not None)
    api_d = higs_cli.design("spillover_hf")
    cli_d = _cli_json(tmp_path, "design", "spillover_hf", "-q")
    c = api_d.controller
    assert list(c.k_h) == cli_d["controller"]["k_h"] and list(c.omega_h) == cli_d["controller"]["omega_h"]
    assert c.implementation.delay_samples == 0 == cli_d["controller"]["implementation"]["delay_samples"]
    assert api_d.delivered.worst_settling_s == cli_d["delivered"]["worst_settling_s"]
