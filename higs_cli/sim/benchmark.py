"""Speed figures of the simulation engine (``higs bench``, ``benchmarks/bench_sim.py``).

Every figure is also given as a ratio to the yardstick :func:`higs_cli.sim.yardstick.reference_loop`
(the loop of ``../shared/bench/refsim.py``: same loop, same plant, same 1 s run), timed in the
same process, interleaved repeat by repeat, so machine speed and load cancel from the ratios.

- ``single_steps_per_s``: one 1 s run of the loop (80 001 samples for MEMS at 80 kHz) on the back
  end the engine picks for it (:func:`higs_cli.sim.sampled.accelerated`; ``single_kernel`` names
  it), storing what ``simulate`` keeps (y, u, x_h, mode), into preallocated buffers, after
  compilation; ``single_accelerated_steps_per_s``: the same run on the generated accelerator
  (:mod:`higs_cli.sim.codegen_single`, forced; for plants of up to 16 states).
- ``single_run_wall_s``: the same through :func:`simulate_discrete` (ZOH, arrays, Trajectory).
- ``batch_sim_steps_per_s``: :func:`higs_cli.sim.batch.sweep` over 256 runs with omega_h spread
  log-uniformly over 0.1x..10x the controller's, 1 s each, metrics on the fly (the generic kernel:
  the sweep's only back end).
- ``batch_peak_rss_mb``: peak resident memory of a fresh process that loads the plant and runs
  that sweep (so it counts the interpreter, numpy, scipy and numba too).
- ``reference_generic_steps_per_s``: the yardstick; ``*_vs_reference`` ratios.
- ``flops_per_step``, ``fma_peak_flops_per_s_per_thread`` (measured), ``*_fraction_of_fma_peak``.
- ``python_control_steps_per_s``: the same sampled loop as a python-control discrete ``nlsys``
  over a short span, when ``control`` is installed (it is not a dependency).
Timings depend on the machine and on its load: quote the ratios, with the machine.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from typing import Any, Callable

import numpy as np

from higs_cli.data import bundled  # noqa: E402

MEMS = bundled("mems_2dof")
PAPER = bundled("mems_2dof_paper", "controller")


@dataclass(frozen=True)
class BenchResult:
    single_steps_per_s: float
    single_run_wall_s: float
    batch_sim_steps_per_s: float
    batch_runs: int
    batch_steps_per_run: int
    batch_threads: int
    batch_peak_rss_mb: float | None
    python_control_steps_per_s: float | None
    speedup_vs_python_control: float | None
    repeats: int
    cpu_count: int
    load_average_1min: float | None
    targets: dict[str, float]
    plant: str = "mems_2dof"
    controller: str = "mems_2dof_paper"
    states: int = 4
    channels: int = 2
    sweep_kernel: str = ""
    reference_generic_steps_per_s: float | None = None
    single_vs_reference: float | None = None
    batch_vs_reference: float | None = None
    flops_per_step: int | None = None
    fma_peak_flops_per_s_per_thread: float | None = None
    batch_fraction_of_fma_peak: float | None = None
    single_fraction_of_fma_peak: float | None = None
    single_kernel: str = ""
    single_accelerated_steps_per_s: float | None = None
    single_accelerated_vs_reference: float | None = None
    cpu_flags: str = ""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _mems(plant_path=None, controller_path=None):
    """(plant, controller, implementation) of the benchmark loop (default: MEMS + paper)."""
    from higs_cli.io.files import load_controller, load_plant

    plant = load_plant(plant_path or MEMS)
    ctrl = load_controller(controller_path or PAPER)
    return plant, ctrl, plant.implementation.merged(ctrl.implementation)


def _median_time(fn: Callable[[], Any], repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def sweep_args(runs: int = 256, duration_s: float = 1.0, plant_path=None, controller_path=None):
    from higs_cli.sim.scenarios import Scenario

    plant, ctrl, imp = _mems(plant_path, controller_path)
    f = np.geomspace(0.1, 10.0, runs)
    k_h = np.tile(ctrl.k_h, (runs, 1))
    omega_h = np.outer(f, ctrl.omega_h)
    return plant.ss, ctrl.type, k_h, omega_h, Scenario(kind="pulse", duration_s=duration_s), imp


def batch_rss_child() -> None:
    """Entry point of the fresh process that measures the sweep's peak memory."""
    from higs_cli.sim.batch import sweep

    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 256
    paths = [a or None for a in sys.argv[2:4]] + [None, None]
    sweep(*sweep_args(runs, 1.0, paths[0], paths[1]))
    print(json.dumps({"peak_rss_mb": _peak_rss_mb()}))


def _peak_rss_mb() -> float:
    """Peak resident memory of this process image: VmHWM (Linux; unlike ru_maxrss it is not
    inherited from the parent across fork + exec), else ru_maxrss."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _python_control_rate(ss, ctrl, imp, steps: int = 2000) -> float | None:
    try:
        import control as ct
    except ImportError:
        return None
    from higs_cli.sim.kernels import integrate_project
    from higs_cli.sim.sampled import sample_period, t_omega_h, zoh_matrices

    T = sample_period(imp.sample_rate_hz)
    Ad, Bd = zoh_matrices(ss, imp.sample_rate_hz)
    C = ss.C
    k = np.asarray(ctrl.k_h, float)
    t_om = t_omega_h(imp.sample_rate_hz, ctrl.omega_h)
    n = ss.n_states
    step = integrate_project.py_func   # the engine's step, interpreted (python-control calls back per sample)

    def upd(t, z, w, params):
        x, xh = z[:n], z[n:]
        xn = Ad @ x + Bd @ (xh + w)
        e, en = C @ x, C @ xn
        return np.concatenate([xn, [step(xh[i], t_om[i], e[i], k[i] * en[i])[0] for i in range(len(k))]])

    def out(t, z, w, params):
        return C @ z[:n]

    sys_ = ct.nlsys(upd, out, dt=T, states=n + len(k), inputs=ss.n_inputs, outputs=ss.n_outputs)
    t = np.arange(steps) * T
    w = np.full((ss.n_inputs, steps), 0.1)
    t0 = time.perf_counter()
    ct.input_output_response(sys_, t, w, np.zeros(n + len(k)))
    return steps / (time.perf_counter() - t0)


def _single_kernel(ss, ctrl, sc, imp, accelerate=None):
    """A closure running the single-run kernel into preallocated buffers (storing what
    ``simulate`` keeps), its sample count and the loop."""
    from higs_cli.sim.discrete import loop_runner
    from higs_cli.sim.sampled import sampled_loop

    loop = sampled_loop(ss, ctrl, sc, imp)
    run, _ = loop_runner(loop, ("y", "u", "x_h", "mode"), accelerate=accelerate)
    return run, loop.samples, loop


def _cpu_flags() -> str:
    """The SIMD flags of this CPU that matter for the kernels (Linux), e.g. ``avx2 fma avx512f``."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("flags"):
                    have = set(line.split(":", 1)[1].split())
                    return " ".join(f for f in ("sse4_2", "avx", "avx2", "fma", "avx512f") if f in have)
    except OSError:
        pass
    return ""


def _child_rss(runs, plant_path, controller_path) -> float | None:
    code = "from higs_cli.sim.benchmark import batch_rss_child; batch_rss_child()"
    argv = [sys.executable, "-c", code, str(runs), str(plant_path or ""), str(controller_path or "")]
    try:
        p = subprocess.run(argv, capture_output=True, text=True, timeout=600)
        return float(json.loads(p.stdout.strip().splitlines()[-1])["peak_rss_mb"])
    except (subprocess.SubprocessError, ValueError, IndexError, KeyError):
        return None


def run_benchmark(*, repeats: int = 7, runs: int = 256, measure_rss: bool = True,
                  threads: int | None = None, progress: Callable[[str], None] | None = None,
                  plant_path: str | None = None, controller_path: str | None = None) -> BenchResult:
    """Measure the figures listed in the module docstring (default loop: MEMS + paper controller).

    The yardstick and the FMA peak are timed interleaved with the kernels, repeat by repeat, so
    machine load hits all alike.
    """
    from higs_cli.sim import yardstick as ys
    from higs_cli.sim.batch import sweep
    from higs_cli.sim.discrete import simulate_discrete
    from higs_cli.sim.sampled import ACCELERATE_MAX_STATES, accelerated
    from higs_cli.sim.scenarios import Scenario

    say = progress or (lambda _m: None)
    plant, ctrl, imp = _mems(plant_path, controller_path)
    ss = plant.ss
    sc = Scenario(kind="pulse", duration_s=1.0)
    say("compiling")
    simulate_discrete(ss, ctrl, sc, imp)
    single, N, loop = _single_kernel(ss, ctrl, sc, imp)
    can_accelerate = ss.n_states <= ACCELERATE_MAX_STATES
    single_acc = _single_kernel(ss, ctrl, sc, imp, accelerate=True)[0] if can_accelerate else None
    ref = ys.reference_args(loop.Ad, loop.Bd, loop.C, loop.k_h, loop.t_omega_h, N, imp.sample_rate_hz)
    args = sweep_args(runs, 1.0, plant_path, controller_path)
    jobs = {"single": single, "ref": ref, "batch": lambda: sweep(*args, threads=threads),
            "fma": lambda: ys.fma_peak(2_000_000, 1)}
    if can_accelerate:
        jobs["single_acc"] = single_acc
    for name, job in jobs.items():
        job() if name != "fma" else ys.fma_peak(1000, 1)
    res = sweep(*args, threads=threads)
    say("timing")
    times: dict[str, list] = {k: [] for k in jobs}
    for _ in range(repeats):
        for name, job in jobs.items():
            if name == "fma":
                times[name].append(job())
            else:
                times[name].append(_median_time(job, 1))
    med = {k: float(np.median(v)) for k, v in times.items()}
    t_wall = _median_time(lambda: simulate_discrete(ss, ctrl, sc, imp), repeats)
    rss = None
    if measure_rss:
        say("batch memory (fresh process)")
        rss = _child_rss(runs, plant_path, controller_path)
    say("python-control")
    pc = _python_control_rate(ss, ctrl, imp)
    single_rate, ref_rate = N / med["single"], N / med["ref"]
    batch_rate = res.sim_steps / med["batch"]
    single_acc_rate = N / med["single_acc"] if can_accelerate else None
    n_thr = int(threads or os.cpu_count() or 1)
    c = len(ctrl.k_h)
    flops = ys.flops_per_step(ss.n_states, ss.n_inputs, ss.n_outputs, c)
    peak = med["fma"]
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = None
    ctype = {"higs": 1, "multi_higs": 1, "cascade_higs": 2}[ctrl.type]
    shape = f"n{ss.n_states} m{ss.n_inputs} p{ss.n_outputs} ctype{ctype} delay{int(imp.delay_samples or 0)}"

    def kind(acc: bool) -> str:
        return f"{'generated' if acc else 'generic'} {shape}"

    return BenchResult(
        single_steps_per_s=single_rate, single_run_wall_s=t_wall,
        batch_sim_steps_per_s=batch_rate, batch_runs=runs, batch_steps_per_run=res.steps,
        batch_threads=n_thr, batch_peak_rss_mb=rss,
        python_control_steps_per_s=pc, speedup_vs_python_control=(single_rate / pc if pc else None),
        repeats=repeats, cpu_count=os.cpu_count() or 1, load_average_1min=load,
        targets={"batch_peak_rss_mb": 200.0, "single_vs_reference": 3.0, "batch_vs_reference": 8.0,
                 "single_accelerated_vs_reference": 3.0},
        plant=plant.name, controller=str(getattr(ctrl, "name", None) or controller_path or "mems_2dof_paper"),
        states=ss.n_states, channels=ss.n_inputs,
        sweep_kernel=kind(False),
        reference_generic_steps_per_s=ref_rate, single_vs_reference=single_rate / ref_rate,
        batch_vs_reference=batch_rate / ref_rate, flops_per_step=flops, fma_peak_flops_per_s_per_thread=peak,
        batch_fraction_of_fma_peak=batch_rate * flops / (peak * n_thr),
        single_fraction_of_fma_peak=single_rate * flops / peak,
        single_kernel=kind(can_accelerate and accelerated(loop)),
        single_accelerated_steps_per_s=single_acc_rate,
        single_accelerated_vs_reference=single_acc_rate / ref_rate if single_acc_rate else None,
        cpu_flags=_cpu_flags())
