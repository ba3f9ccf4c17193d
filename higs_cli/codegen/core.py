"""Assemble the generated files."""

from __future__ import annotations

from higs_cli.codegen.spec import ControllerSpec, LoopSpec


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("higs")
    except Exception:  # not installed (a source checkout on sys.path)
        return "(dev)"


def generate(spec: ControllerSpec, loop: LoopSpec | None = None, *, simulink: bool = False,
             float_dev: dict | None = None) -> dict[str, str]:
    """The generated files as ``{file name: text}``.

    Parameters
    ----------
    spec : ControllerSpec
        The controller (:func:`higs_cli.codegen.controller_spec`).
    loop : LoopSpec, optional
        With it, the closed-loop harness ``PREFIX_loop_test.c`` is generated.
    simulink : bool
        Also generate the level-2 C MEX S-Function ``PREFIX_sfun.c``.
    float_dev : dict, optional
        The measured single-vs-double deviation (:func:`higs_cli.codegen.reference.float_deviation`),
        stated in the README.
    """
    from higs_cli.codegen.emit_c import header, source
    from higs_cli.codegen.emit_readme import readme

    v = _version()
    p = spec.prefix
    files = {f"{p}.h": header(spec, v), f"{p}.c": source(spec, v)}
    if loop is not None:
        from higs_cli.codegen.emit_loop import loop_test

        files[f"{p}_loop_test.c"] = loop_test(spec, loop, v)
    if simulink:
        from higs_cli.codegen.emit_simulink import sfunction

        files[f"{p}_sfun.c"] = sfunction(spec, v)
    files["README.md"] = readme(spec, [*files, "README.md"], v, loop, float_dev)
    return files
