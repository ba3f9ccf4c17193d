"""`higs codegen`: the controller file as C code (header, source, loop test, S-Function, README)."""

from __future__ import annotations

from typing import Optional

import typer

from higs_cli.cli.commands.common import LENIENT_CONTEXT, fail, one_line_errors, reject_extra_args, stdout_console

HELP = """Generate C code of the HIGS controller in CTRL for the real-time target.

Writes into --out: PREFIX.h and PREFIX.c (C99/C11, no allocation, no libm, no globals but static
const parameters; PREFIX_init, PREFIX_reset, PREFIX_step(state, e, u) for one sample), and a
README.md. The sample rate, delay_samples and output_limit come from the controller file's
implementation block (merged over the plant's, with --plant); --sample-rate-hz sets the rate, and
is required when the file's rate is the stand-in of a design (design.sample_rate_source: stand-in). With --plant, PREFIX_loop_test.c
closes the loop with the exact ZOH plant on the pulse scenario of `higs simulate` and prints the
trajectory. --simulink adds a level-2 C MEX S-Function. --real float builds single precision and
reports its measured deviation from double on that scenario (with --plant).

The double build reproduces `higs simulate --engine discrete` bit for bit when compiled without
floating-point contraction: cc -std=c11 -O2 -ffp-contract=off. Sign convention: positive
feedback, e = y, plant input u = HIGS(e) + w.

Exit codes: 0 files written; 2 bad input or option (one line names the file or option, the field
and what was expected)."""


def register(app: typer.Typer) -> None:
    @app.command("codegen", help=HELP, context_settings=LENIENT_CONTEXT)
    @one_line_errors
    def codegen_cmd(
        ctx: typer.Context,
        ctrl_file: Optional[str] = typer.Argument(None, metavar="CTRL", help="Controller file (YAML).",
                                                  show_default=False),
        plant_file: Optional[str] = typer.Option(None, "--plant", metavar="PLANT", help="Plant file: adds the loop test harness.",
                                                 show_default=False),
        out: Optional[str] = typer.Option(None, "--out", metavar="DIR", help="Folder for the generated files.", show_default=False),
        real: str = typer.Option("double", "--real", metavar="TYPE", help="double | float."),
        prefix: str = typer.Option("higs_ctrl", "--prefix", metavar="NAME", help="C name prefix (a C identifier)."),
        simulink: bool = typer.Option(False, "--simulink", help="Also write a Simulink S-Function wrapper."),
        sample_rate: Optional[float] = typer.Option(None, "--sample-rate-hz", metavar="HZ",
                                                    help="The device's sample rate, Hz (needed when the controller "
                                                         "file's rate is a design stand-in) [default: the file's]."),
    ) -> None:
        reject_extra_args(ctx, "codegen")
        from higs_cli.codegen.spec import check_prefix

        if ctrl_file is None:
            fail("command line: CTRL: missing controller file (higs codegen CTRL --out DIR)", 2)
        if out is None:
            fail("command line: --out: missing output folder", 2)
        if real not in ("double", "float"):
            fail(f"command line: --real: expected double or float, got {real!r}", 2)
        bad = check_prefix(prefix)
        if bad:
            fail(f"command line: --prefix: {bad}", 2)
        if sample_rate is not None and not (sample_rate > 0 and sample_rate <= 1e9):
            fail(f"command line: --sample-rate-hz: expected a rate in (0, 1e9] Hz, got {sample_rate:g}", 2)
        _run(ctrl_file, plant_file, out, real, prefix, simulink, sample_rate)


def _sha256(path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def _run(ctrl_file: str, plant_file: Optional[str], out: str, real: str, prefix: str, simulink: bool,
         sample_rate: Optional[float] = None) -> None:
    from pathlib import Path

    from higs_cli.codegen import controller_spec, generate, loop_spec
    from higs_cli.data import resolve
    from higs_cli.errors import InputError
    from higs_cli.io.atomic import write_text
    from higs_cli.io.files import check_controller_fits, load_controller, load_plant
    from higs_cli.plant import Implementation
    from higs_cli.sim.scenarios import make_scenario

    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise InputError("command line", "--out", f"{out} exists and is not a folder")
    ctrl = load_controller(ctrl_file)
    ctrl_path = resolve(ctrl_file, "controller")
    plant = None
    imp = Implementation()
    if plant_file is not None:
        plant = load_plant(plant_file)
        check_controller_fits(plant, ctrl, ctrl_file)
        imp = plant.implementation
    imp = imp.merged(ctrl.implementation)
    if sample_rate is not None:
        imp = imp.merged(Implementation(sample_rate_hz=float(sample_rate)))
    elif (ctrl.extra or {}).get("sample_rate_source") == "stand-in":
        raise InputError(ctrl_file, "implementation.sample_rate_hz",
                         f"the file's {imp.sample_rate_hz:g} Hz is a design stand-in (design.sample_rate_source: "
                         "stand-in), not the device's rate; give --sample-rate-hz")
    spec = controller_spec(ctrl, imp, prefix=prefix, real=real, source=str(ctrl_file), sha256=_sha256(ctrl_path))
    loop = dev = None
    if plant is not None:
        ss = plant.ss
        src = plant.source_file or plant_file
        if ss is None:
            raise InputError(src, "state_space", "the loop test needs a state-space model (this plant has only FRD data)")
        sc = make_scenario("pulse", n_states=ss.n_states, n_inputs=ss.n_inputs, sample_rate_hz=spec.sample_rate_hz)
        loop = loop_spec(plant, spec, sc, sha256=_sha256(resolve(plant_file, "plant")))
        if real == "float":
            from higs_cli.codegen.reference import float_deviation

            dev = float_deviation(spec, loop)
    files = generate(spec, loop, simulink=simulink, float_dev=dev)
    for name, text in files.items():
        write_text(folder / name, text)
    con = stdout_console()
    con.soft_wrap = True
    from higs_cli.cli.markup import markup_text as esc  # paths: rich markup and control characters

    con.print(f"wrote {esc(out)}/: {', '.join(files)}")
    if dev is not None:
        con.print(f"single precision on the pulse scenario: max |y_float - y_double| = {dev['max_abs']:.3g} "
                  f"({dev['relative']:.3g} of max |y|)")
    elif real == "float":
        con.print("single precision: give --plant to measure its deviation from double on the pulse scenario")
    if loop is not None:
        c, t = folder / f"{prefix}.c", folder / f"{prefix}_loop_test.c"
        con.print(f"check: cc -std=c11 -O2 -ffp-contract=off {esc(c)} {esc(t)} -o {prefix}_loop_test && ./{prefix}_loop_test > run.txt")
