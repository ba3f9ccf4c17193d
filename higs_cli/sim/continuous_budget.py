"""Work budgets of the continuous engine, decided from the scenario and the loop before a run builds anything.

The sizes come from the engine's own definitions (its event cap, its step bound), so they live with
the engine; the generic run budgets (bytes, seconds, probe runs) are :mod:`higs_cli.io.budget`.
"""

from __future__ import annotations

import math
from typing import Any

from higs_cli.errors import ArgumentError
from higs_cli.io.budget import MAX_CONTINUOUS_SAMPLES, floor3

# ---------------------------------------------------------------- continuous engine: input work
# Input segments per run of the continuous engine: each pulse edge (or chirp interpolation knot)
# starts a new exact arc (a settle, a mode lookup, a guard scan), about the cost of one output
# sample, and the segments are built up front: 4e8 of them (a 1e9 Hz pulse over 0.2 s) end in a
# MemoryError after a minute. Same bound as the output samples.
MAX_CONTINUOUS_SEGMENTS = MAX_CONTINUOUS_SAMPLES
# the chirp's interpolation knots are 0.2 / omega_max apart (higs_cli.sim.continuous_model._chirp_exo)
CHIRP_KNOTS_PER_RAD = 1 / 0.2


def continuous_input_work(scenario: Any) -> tuple[float, float]:
    """``(input segments, mode switches implied)`` of a continuous-engine run, from the scenario alone.

    Counted in closed form (nothing of the run's size is built). Segments: two per pulse period
    (its edges), the chirp's interpolation knots, one per input-file row. Switches implied: a HIGS element whose input
    crosses zero with its state away from zero is projected into gain mode there, so an element
    driven by a sine or chirp switches at least twice per period: ``2 x periods`` (one element
    counted, a lower bound); pulses imply none for sure.
    """
    T, kind = float(scenario.duration_s), scenario.kind
    active = max(0.0, T - max(0.0, float(getattr(scenario, "start_s", 0.0))))
    if kind == "pulse":
        return 2.0 * float(scenario.frequency_hz) * active + 2.0, 0.0
    if kind == "chirp":
        f_hi = max(float(scenario.frequency_hz), float(scenario.f1_hz))
        periods = 0.5 * (float(scenario.frequency_hz) + float(scenario.f1_hz)) * active
        return math.ceil(T * 2 * math.pi * f_hi * CHIRP_KNOTS_PER_RAD) + 2.0, 2.0 * periods
    if kind == "sine":
        return 2.0, 2.0 * float(scenario.frequency_hz) * active
    if kind == "file" and scenario.file_t is not None:   # one linear piece per row inside the run
        import numpy as np

        ft = np.asarray(scenario.file_t, float)
        return float(np.count_nonzero((ft > 0) & (ft < T))) + 2.0, 0.0
    return 2.0, 0.0


def check_continuous_input(scenario: Any) -> None:
    """Refuse a continuous-engine run whose input implies more segments or switches than one run
    takes (before the engine builds anything), naming the frequency argument that sets them.

    Raises
    ------
    ArgumentError
        ``scenario.frequency_hz`` (pulse, sine, a chirp starting high) or ``scenario.f1_hz``
        (a chirp ending high), with the largest accepted value at this duration; ``input_file``
        (an input file with too many rows inside the run).
    """
    from higs_cli.sim.continuous import simulate_continuous  # its event cap; imported late (it imports numba)

    # the switches a run may make before the engine calls it Zeno-like (its one definition)
    max_switches = simulate_continuous.__kwdefaults__["max_events"]
    segments, switches = continuous_input_work(scenario)
    kind, f0 = scenario.kind, float(scenario.frequency_hz)
    arg = "scenario.f1_hz" if kind == "chirp" and float(scenario.f1_hz) > f0 else "scenario.frequency_hz"
    f = float(scenario.f1_hz) if arg == "scenario.f1_hz" else f0
    T = float(scenario.duration_s)
    active = max(1e-300, T - max(0.0, float(getattr(scenario, "start_s", 0.0))))
    what = f"the continuous engine on a {f:g} Hz {kind} over {T:g} s"
    if kind == "file" and segments > MAX_CONTINUOUS_SEGMENTS:
        raise ArgumentError("input_file", f"the continuous engine needs one input segment per row of the input "
                            f"file inside the run, {segments - 2:.0f} rows in {T:g} s; at most "
                            f"{MAX_CONTINUOUS_SEGMENTS:.3g} per run (use the discrete engine, or fewer rows)")
    if segments > MAX_CONTINUOUS_SEGMENTS:
        per_hz = 2 * active if kind == "pulse" else T * 2 * math.pi * CHIRP_KNOTS_PER_RAD
        raise ArgumentError(arg, f"{what} needs {segments:.3g} input segments "
                            f"({'two per period' if kind == 'pulse' else 'interpolation knots'}); at most "
                            f"{MAX_CONTINUOUS_SEGMENTS:.3g} per run: the largest accepted value is "
                            f"{floor3((MAX_CONTINUOUS_SEGMENTS - 2) / per_hz):g} Hz at this duration "
                            "(or use the discrete engine)")
    if switches > max_switches:
        per_hz = active if kind == "chirp" else 2 * active       # switches per Hz of the argument
        others = min(f0, float(scenario.f1_hz)) * active if kind == "chirp" else 0.0
        raise ArgumentError(arg, f"{what} implies at least {switches:.3g} HIGS mode switches (two per period "
                            f"of the input); at most {max_switches:.3g} per run: the largest accepted "
                            f"value is {floor3(max(0.0, max_switches - others) / per_hz):g} Hz at this "
                            "duration (or use the discrete engine)")


# Guard-sampling steps per run of the continuous engine. Its step is at most 2 N_FINE / ||M||_1
# (the Taylor conditioning bound of higs_cli.sim.continuous), so T ||M||_1 / (2 N_FINE) is a LOWER
# bound on the steps a run takes: refusing past it never refuses a run that would fit. A sanity
# bound far above any physical loop (the MEMS loop takes about 3e4 steps in 0.2 s): it stops the
# absurd ones (omega_h = 1e300: 1e300 steps, which overflow instead of ending) before they start.
MAX_CONTINUOUS_STEPS = 1e9


def check_continuous_steps(ss: Any, controller: Any, scenario: Any, source: str = "plant") -> None:
    """Refuse a continuous-engine run whose loop is so fast that the guard steps it needs over the
    duration pass :data:`MAX_CONTINUOUS_STEPS` (or overflow), naming the gains that make it fast.

    ``source`` (the plant file) is named when the loop cannot be built at all (``D != 0``).

    Raises
    ------
    InputError
        ``controller.omega_h`` / ``controller.k_h`` of the controller file, with the loop's norm.
    """
    import numpy as np

    from higs_cli.errors import InputError
    from higs_cli.sim.continuous_model import N_FINE, LoopModel

    if controller is None:
        return
    from higs_cli.sim.trajectory import MODE_GAIN, MODE_INTEGRATOR

    model = LoopModel.build(ss, controller, scenario, source=source)
    with np.errstate(over="ignore", invalid="ignore"):
        norms = {modes: model.mode(modes).norm1 for modes in model._probe_modes()}
        norm = max(norms.values())
        steps = float(scenario.duration_s) * norm / (2 * N_FINE)
    if steps <= MAX_CONTINUOUS_STEPS:   # False for NaN/inf too
        return
    # all elements in integrator mode: the norm omega_h sets; in gain mode: the one k_h sets
    by_omega, by_gain = norms[(MODE_INTEGRATOR,) * model.nh], norms[(MODE_GAIN,) * model.nh]
    if not np.isfinite(by_gain):
        return  # k_h overflows the loop matrices: the engine refuses that, naming controller.k_h
    src = getattr(controller, "source_file", "") or getattr(controller, "name", "") or "controller"
    raise InputError(src, "controller.omega_h" if not by_gain >= by_omega else "controller.k_h", f"expected a loop the continuous engine can step through: with "
                     f"k_h = {', '.join(f'{k:g}' for k in controller.k_h)} and omega_h = "
                     f"{', '.join(f'{w:g}' for w in controller.omega_h)} the loop matrix has norm {norm:.3g} /s, "
                     f"so {scenario.duration_s:g} s needs more than {steps:.3g} steps (at most "
                     f"{MAX_CONTINUOUS_STEPS:.3g}; or use the discrete engine)")
