"""`higs bench`: speed figures of the simulation engine against the refsim yardstick, in one run."""

from __future__ import annotations

from typing import Optional

import typer

from higs_cli.cli.commands.common import (
    LENIENT_CONTEXT,
    emit_json,
    fail,
    one_line_errors,
    output_mode,
    reject_extra_args,
    stderr_console,
    stdout_console,
)

HELP = """Measure the simulation engine on the bundled MEMS plant with the paper's controller
(or on --plant FILE with --controller CTRL).

Every speed is also given as a ratio to reference_generic_steps_per_s, the yardstick: the plain
generic numba loop of ../shared/bench/refsim.py on the same plant and the same 1 s run, timed in
the same process (the *_vs_reference ratios cancel machine speed and load).
single_steps_per_s: one 1 s run on the back end the engine picks for it (the generic kernel,
compiled once per install, unless the run is very long); single_accelerated_steps_per_s: the same
run on the kernel generated for the plant's shape (the same bits). batch_sim_steps_per_s: 256 runs
with omega_h spread over 0.1x..10x the controller's, metrics on the fly (the generic lock-step
kernel, vectorized across runs). batch_peak_rss_mb: peak memory of a
fresh process running that sweep; python-control's discrete nlsys on the same loop over a short
span, when python-control is installed. Medians over --repeats. flops_per_step and the fraction of
this machine's measured FMA throughput (one thread, times the sweep's threads) say how far the
kernels are from the hardware.

Exit codes: 0 done; 2 bad option."""

def register(app: typer.Typer) -> None:
    @app.command("bench", help=HELP, context_settings=LENIENT_CONTEXT)
    @one_line_errors
    def bench_cmd(
        ctx: typer.Context,
        json_path: Optional[str] = typer.Option(None, "--json", metavar="PATH", help="Write the figures as JSON "
                                                "('-': stdout).", show_default=False),
        repeats: int = typer.Option(7, "--repeats", metavar="N", min=1, max=100, help="Timed repeats (median)."),
        jobs: Optional[int] = typer.Option(None, "--jobs", "-j", metavar="N", min=1,
                                           help="Worker threads for the sweep [default: all CPUs].", show_default=False),
        threads: Optional[int] = typer.Option(None, "--threads", hidden=True, min=1, help="Deprecated: --jobs."),
        quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress and no table; files only."),
        plant: Optional[str] = typer.Option(None, "--plant", metavar="FILE",
                                            help="Plant file [default: bundled mems_2dof].", show_default=False),
        controller: Optional[str] = typer.Option(None, "--controller", metavar="FILE",
                                                 help="Controller file (needed with --plant).", show_default=False),
        runs: int = typer.Option(256, "--runs", metavar="N", min=1, max=100000, help="Runs of the sweep."),
    ) -> None:
        reject_extra_args(ctx, "bench")
        output_mode(json_path, quiet)
        threads = jobs if jobs is not None else threads
        if plant is not None and controller is None:
            fail("command line: --controller: expected a controller file with --plant (the sweep needs k_h, omega_h)", 2)
        from higs_cli.sim.benchmark import run_benchmark

        err = stderr_console()
        with err.status("benchmark") as status:
            res = run_benchmark(repeats=int(repeats), threads=threads, runs=int(runs),
                                plant_path=plant, controller_path=controller,
                                progress=lambda m: status.update(f"benchmark: {m}"))
        con = stdout_console()
        from higs_cli.cli.markup import markup_text as esc  # names from the plant/controller files

        d = res.to_dict()
        for key in ("reference_generic_steps_per_s", "single_steps_per_s", "single_vs_reference",
                    "single_accelerated_steps_per_s", "single_accelerated_vs_reference", "single_run_wall_s",
                    "batch_sim_steps_per_s", "batch_vs_reference", "batch_peak_rss_mb", "python_control_steps_per_s",
                    "speedup_vs_python_control", "flops_per_step", "fma_peak_flops_per_s_per_thread",
                    "batch_fraction_of_fma_peak", "single_fraction_of_fma_peak"):
            v = d[key]
            target = d["targets"].get(key)
            tgt = "" if target is None else f"   (target {'<' if 'rss' in key else '>='} {target:.3g})"
            con.print(f"{key:32s} {('n/a' if v is None else f'{v:.4g}'):>12s}{tgt}")
        con.print(f"loop: {esc(res.plant)} ({res.states} states, {res.channels} channels) with {esc(res.controller)}; "
                  f"single run: {res.single_kernel}; sweep: {res.sweep_kernel}")
        con.print(f"batch: {res.batch_runs} runs x {res.batch_steps_per_run} steps on {res.batch_threads} thread(s); "
                  f"{res.cpu_count} CPU(s) ({res.cpu_flags or 'flags n/a'}), load average "
                  f"{'n/a' if res.load_average_1min is None else f'{res.load_average_1min:.2f}'}")
        if json_path is not None:
            emit_json(json_path, d)
            if json_path != "-":
                con.print(f"wrote {esc(json_path)}")
