"""The docstring examples of the public API run as doctests, against the installed package.

The modules are the package itself and every module that defines a name of ``higs_cli.__all__``, so
an example added anywhere in the public API is run, and an example whose output is not the true
output fails. The examples are the documentation's (the API reference shows them), so they compare
with what a user sees: verdicts printed, numbers formatted to the digits that are stated.
"""

from __future__ import annotations

import doctest
import importlib
import inspect

import pytest

import higs_cli


def _public_modules() -> list[str]:
    names = {"higs_cli", "higs_cli.api"}
    for name in higs_cli.__all__:
        obj = getattr(higs_cli, name)
        names.add(obj.__name__ if inspect.ismodule(obj) else obj.__module__)
    return sorted(names)


# Modules whose examples are the API's introduction: they must keep at least one.
WITH_EXAMPLES = ("higs_cli", "higs_cli.api", "higs_cli.plant", "higs_cli.controller", "higs_cli.errors",
                 "higs_cli.io.files")
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


@pytest.mark.parametrize("module_name", _public_modules())
def test_docstring_examples(module_name):
    module = importlib.import_module(module_name)
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    for test in doctest.DocTestFinder().find(module, module_name):
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {module_name} failed (see stdout)"
    if module_name in WITH_EXAMPLES:
        assert result.attempted > 0, f"{module_name} lost its docstring examples"


def test_the_modules_that_must_hold_examples_are_searched():
    assert set(WITH_EXAMPLES) <= set(_public_modules())
