"""First design after install: compile the sweep and comparison kernels in a helper process.

On an empty numba cache a design compiles three kernels one after the other (the open loop, the
sweep's chunk kernel, the closed loop the comparison simulates), each several seconds. While the
main process imports cvxpy and certifies the plant (single-threaded, seconds), the second core is
idle: :func:`start` runs ``python -m higs_cli.synthesis.warmup`` there, which runs one tiny sweep and one
short closed-loop simulation of the plant's shape, so numba compiles exactly the kernels the design
will call and writes them to its on-disk cache. The main process waits for the helper's "sweep"
line right before its first sweep run (the ``before_sweep`` hook of :func:`higs_cli.synthesis.design`) and
for its end before the comparison, then loads the kernels instead of compiling them again. The
open-loop kernel, needed first, the main process normally compiles itself (the helper's comparison
runs an open loop too and loads it if it is cached by then).

Nothing here changes a result: the helper's outputs are discarded, the main process runs the same
kernels either way (compiled by itself or loaded from the cache the helper wrote; numba writes its
cache files atomically). With a warm cache, or on a host without an idle core, no helper starts;
``HIGS_WARMUP=0`` disables it, ``HIGS_WARMUP=1`` starts it whatever the load.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from typing import Any

import numpy as np


def spec(ss: Any, ctrl_type: str, implementation: Any, closed_loop: bool) -> dict[str, Any]:
    """JSON-ready description of what to compile: the plant matrices, controller type, delay."""
    return {"A": np.asarray(ss.A, float).tolist(), "B": np.asarray(ss.B, float).tolist(),
            "C": np.asarray(ss.C, float).tolist(), "D": np.asarray(ss.D, float).tolist(),
            "ctrl_type": ctrl_type, "sample_rate_hz": float(implementation.sample_rate_hz),
            "delay_samples": int(implementation.delay_samples or 0),
            "output_limit": None if implementation.output_limit is None else list(implementation.output_limit),
            "closed_loop": bool(closed_loop),
            # numba compiles one specialisation per array flag too: a plant read from a file has
            # read-only matrices, and C and D reach the kernels as they are
            "read_only": [k for k in ("A", "B", "C", "D") if not np.asarray(getattr(ss, k)).flags.writeable]}


def kernels_cached(ss: Any, ctrl_type: str, implementation: Any) -> bool:
    """True when the sweep kernel of this loop shape is in numba's cache (not a fresh install), or
    when the shape is not one of the generated kernels the helper is for.

    Reads numba's cache index (an internal structure): on any surprise the answer is True, so the
    worst case is a helper not started, never a wrong result.
    """
    try:
        from higs_cli.sim import codegen_kernels as cg
        from higs_cli.sim import kernels_batch as kb
        from higs_cli.sim.discrete import CTYPE
        from higs_cli.synthesis.sweep import CHUNK

        n, m, p = ss.n_states, ss.n_inputs, ss.n_outputs
        if n > cg.MAX_STATES:
            return True
        fn = cg.chunk_kernel(n, m, p, CTYPE[ctrl_type], int(implementation.delay_samples or 0),
                             kb.lanes_for(CHUNK), kb.CONTRACT)   # writes the source; compiles nothing
        return bool(fn._cache._cache_file._load_index())
    except Exception:  # noqa: BLE001 - a missed speed-up only
        return True


def idle_core() -> bool:
    """A core to spare: the 1-minute load average below the CPU count minus one half. Measured on 2
    vCPUs (cold MEMS design): the helper saved 4.8 s at load 0.1-1.4, nothing at 1-2 and cost 4.7 s at
    3.3-3.5, where it only competes with the main process for the cores."""
    try:
        return os.getloadavg()[0] < (os.cpu_count() or 1) - 0.5
    except OSError:
        return False


def start(ss: Any, ctrl_type: str, implementation: Any, closed_loop: bool) -> subprocess.Popen | None:
    """Start the helper when the kernels are not cached yet and a core is idle; None when not needed
    or not possible. ``HIGS_WARMUP=0`` never starts it, ``HIGS_WARMUP=1`` whatever the load."""
    mode = os.environ.get("HIGS_WARMUP", "")
    if mode == "0" or ss is None or implementation.sample_rate_hz is None:
        return None
    if mode != "1" and not idle_core():
        return None
    if np.any(np.asarray(ss.D) != 0) or kernels_cached(ss, ctrl_type, implementation):
        return None
    try:
        proc = subprocess.Popen([sys.executable, "-m", "higs_cli.synthesis.warmup"], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        assert proc.stdin is not None
        proc.stdin.write(json.dumps(spec(ss, ctrl_type, implementation, closed_loop)).encode())
        proc.stdin.close()
    except OSError:
        return None
    return proc


def start_for_design(plant: Any, options: Any, closed_loop: bool) -> subprocess.Popen | None:
    """:func:`start` for what :func:`higs_cli.synthesis.design` will simulate with ``options``; None on any
    doubt (the design itself then reports a bad plant or option as usual)."""
    if plant.ss is None or options.omega_h is not None:   # no sweep: nothing to compile ahead of need
        return None
    try:
        from higs_cli.synthesis.core import controller_type, resolve_scenario, sweep_implementation

        ctype = controller_type(plant, options.ctrl_type)
        scenario, _ = resolve_scenario(plant, options)
        implementation, _ = sweep_implementation(plant, options, scenario.duration_s)
    except Exception:  # noqa: BLE001 - the design reports it
        return None
    return start(plant.ss, ctype, implementation, closed_loop)


def wait_for(proc: subprocess.Popen | None, stage: str, timeout: float = 600.0) -> None:
    """Block until the helper reports ``stage`` done (a line on its stdout), ends, or ``timeout`` s pass.

    Waiting costs at most the rest of one compilation the helper started earlier; not waiting,
    the main process would compile the same kernel again from the start.
    """
    import select
    import time

    if proc is None or proc.stdout is None:
        return
    fd = proc.stdout.fileno()   # raw reads: a buffered readline could hold the line select() waits for
    end = time.monotonic() + timeout
    seen = b""
    while True:
        left = end - time.monotonic()
        if left <= 0 or not select.select([fd], [], [], left)[0]:
            return
        chunk = os.read(fd, 4096)
        if not chunk:
            return
        seen += chunk
        if stage.encode() in seen.split(b"\n")[:-1]:
            return


def wait(proc: subprocess.Popen | None, timeout: float = 600.0) -> None:
    """Let the helper finish (it is at most one compilation away; the main process would otherwise
    compile the same kernel again)."""
    if proc is None:
        return
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        stop(proc)


def stop(proc: subprocess.Popen | None) -> None:
    """End the helper if it still runs (a design that ended early); its finished kernels stay cached."""
    if proc is None or proc.poll() is not None:
        return
    proc.terminate()
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def warm(data: dict[str, Any], done: Any = None) -> list[str]:
    """Make the calls of a design of this shape once, short (compiling their kernels into numba's cache).

    The sweep gets one run, the comparison's closed loop (what :func:`higs_cli.synthesis.compare.compare_designs`
    simulates) a few milliseconds of a pulse train: the argument types, and so the compiled
    specialisations, are those of the design. ``done(stage)`` is called after each stage. Returns what ran.
    """
    from higs_cli.controller import Controller
    from higs_cli.plant import Implementation, StateSpace
    from higs_cli.sim.batch import sweep
    from higs_cli.sim.scenarios import Scenario

    ss = StateSpace(*(np.asarray(data[k], float) for k in ("A", "B", "C", "D")))
    for k in data.get("read_only", ()):
        getattr(ss, k).setflags(write=False)
    lim = data["output_limit"]
    imp = Implementation(sample_rate_hz=data["sample_rate_hz"], delay_samples=data["delay_samples"],
                         output_limit=None if lim is None else tuple(lim))
    ctype = data["ctrl_type"]
    c = 2 if ctype == "cascade_higs" else ss.n_outputs
    k_h, omega_h = np.full((1, c), 1e-3), np.full((1, c), 1.0)
    fs = float(data["sample_rate_hz"])
    sc = Scenario(kind="pulse", amplitude=0.1, frequency_hz=fs / 64, duration_s=128 / fs)
    sweep(ss, ctype, k_h, omega_h, sc, imp)
    ran = ["sweep"]
    if done is not None:
        done("sweep")
    if data.get("closed_loop"):
        # the comparison's closed loop only: its open loop is the one the main process compiles
        # first (the slow test checks that compare_designs then compiles nothing)
        from higs_cli.sim.discrete import simulate_discrete

        simulate_discrete(ss, Controller(type=ctype, k_h=tuple(k_h[0]), omega_h=tuple(omega_h[0])), sc, imp)
        ran.append("closed_loop")
    return ran


if __name__ == "__main__":
    # the main process waits for the "sweep" line before its first sweep run (:func:`wait_for`)
    warm(json.loads(sys.stdin.read()), done=lambda stage: print(stage, flush=True))
