"""The Python API behind ``import higs_cli``: thin functions over the core, taking what a notebook has.

Each function accepts a :class:`~higs_cli.plant.Plant`, a :class:`~higs_cli.plant.StateSpace`, a plant
file or bundled name (``"mems_2dof"``), a python-control system or a scipy.signal LTI object where
a plant is expected, and a :class:`~higs_cli.controller.Controller` or a controller file / bundled name
(``"mems_2dof_paper"``) where a controller is expected. Errors are :class:`~higs_cli.errors.HigsError`
(a ``ValueError``) naming the argument or the file and field.
"""

from __future__ import annotations

import os
from dataclasses import fields, replace
from typing import Any, Callable

import numpy as np

from higs_cli.controller import Controller
from higs_cli.errors import ArgumentError
from higs_cli.plant import Implementation, Plant, StateSpace


def as_plant(plant: Any) -> Plant:
    """A :class:`Plant` from any of the forms the API accepts.

    Parameters
    ----------
    plant : Plant, StateSpace, str, os.PathLike, control or scipy.signal system
        The plant, a plant file or bundled name, or a system of another library.

    Returns
    -------
    Plant
        ``plant`` itself when it is one.
    """
    if isinstance(plant, Plant):
        return plant
    if isinstance(plant, StateSpace):
        return Plant(name="plant", ss=plant)
    if isinstance(plant, (str, os.PathLike)):
        from higs_cli.io.files import load_plant

        return load_plant(plant)
    module = type(plant).__module__.split(".")[0]
    if module == "control":
        return Plant.from_control(plant)
    if module == "scipy":
        return Plant.from_scipy(plant)
    raise ArgumentError("plant", "expected a Plant, a StateSpace, a plant file or bundled name, "
                        f"or a python-control / scipy.signal system, got {type(plant).__name__}")


def as_controller(controller: Any) -> Controller:
    """A :class:`Controller` from a controller, a controller file or a bundled name.

    Parameters
    ----------
    controller : Controller, str or os.PathLike
        The controller, or a controller file / bundled name such as ``"mems_2dof_paper"``.

    Returns
    -------
    Controller
        ``controller`` itself when it is one.
    """
    if isinstance(controller, Controller):
        return controller
    if isinstance(controller, (str, os.PathLike)):
        from higs_cli.io.files import load_controller

        return load_controller(controller)
    raise ArgumentError("controller", f"expected a Controller or a controller file, got {type(controller).__name__}")


def certify(plant: Any) -> Any:
    """Decide whether a plant is strictly NI, NI, NI within its stated precision, or not NI.

    Parameters
    ----------
    plant : Plant, StateSpace, str, control or scipy.signal system
        The plant (see :func:`as_plant` for the accepted forms).

    Returns
    -------
    CertifyResult
        ``verdict`` (``strictly_ni``, ``ni``, ``ni_within_precision``, ``not_ni``), the checks
        with their numbers, violation bands, the independently checked NI-lemma certificate.
    """
    from higs_cli.ni.core import certify as certify_plant

    return certify_plant(as_plant(plant))


def design(plant: Any, options: Any = None, *, certify_result: Any = None,
           progress: Callable[[int, int, str], None] | None = None, **option_fields: Any) -> Any:
    """Design a HIGS controller: K_h from the stability LMI, omega_h from a simulated sweep.

    Parameters
    ----------
    plant : Plant, StateSpace, str, control or scipy.signal system
        The plant (see :func:`as_plant`).
    options : DesignOptions, optional
        All options at once; default ``DesignOptions()``.
    certify_result : CertifyResult, optional
        Reuse a :func:`certify` result instead of certifying again.
    progress : callable(done, total, label), optional
        Called as the sweep advances.
    **option_fields
        Any :class:`~higs_cli.design.DesignOptions` field, replacing the one in ``options``, e.g.
        ``ctrl_type="multi_higs"``, ``margin=0.1``, ``omega_h=(6000, 6000)``, ``force=True``;
        ``scenario`` may be a kind (``"pulse"`` or ``"step"``).

    Returns
    -------
    DesignResult
        The controller (``result.controller``), the LMI margins, the sweep, the guarantee label.
    """
    from higs_cli.design.core import design_controller
    from higs_cli.design.options import DesignOptions
    from higs_cli.sim.scenarios import Scenario

    opts = options if options is not None else DesignOptions()
    known = {f.name for f in fields(DesignOptions)}
    for key in option_fields:
        if key not in known:
            raise ArgumentError(key, f"not a design option; expected one of {', '.join(sorted(known))}")
    if isinstance(option_fields.get("scenario"), str):
        option_fields["scenario"] = Scenario(kind=option_fields["scenario"])
    for key in ("omega_h", "gain_fractions", "weights", "grid_span"):
        if key in option_fields and np.ndim(option_fields[key]) == 0 and option_fields[key] is not None:
            option_fields[key] = (float(option_fields[key]),)
    opts = replace(opts, **option_fields).validate()
    return design_controller(as_plant(plant), opts, certify_result=certify_result, progress=progress)


def simulate(plant: Any, controller: Any, scenario: Any = "pulse", *, engine: str = "discrete",
             sample_rate_hz: float | None = None, implementation: Implementation | None = None,
             **scenario_args: Any) -> Any:
    """Simulate a plant open loop and with a HIGS controller on one scenario.

    Parameters
    ----------
    plant : Plant, StateSpace, str, control or scipy.signal system
        The plant (see :func:`as_plant`); it needs a state-space model.
    controller : Controller, str or os.PathLike
        The controller (see :func:`as_controller`).
    scenario : Scenario or str
        A :class:`~higs_cli.sim.scenarios.Scenario`, or its kind: ``pulse`` (the paper's experiment),
        ``step``, ``sine``, ``chirp``, ``file`` or ``initial``.
    engine : str
        ``discrete`` (the sampled controller, needs a sample rate) or ``continuous`` (exact hybrid loop).
    sample_rate_hz : float, optional
        The controller's sample rate, overriding the plant's and controller's ``implementation``.
    implementation : Implementation, optional
        Sample rate, computation delay and output limit, overriding the files' values.
    **scenario_args
        With a scenario kind: ``duration``, ``amplitude``, ``frequency_hz``, ``duty``, ``f1_hz``,
        ``start_s``, ``input_file``, ``x0``, ``channels`` (1-based plant inputs).

    Returns
    -------
    SimResult
        Open- and closed-loop trajectories, metrics per output, invariants, DC-gain change.
    """
    from higs_cli.io.scenario_files import make_scenario
    from higs_cli.sim.engine import simulate as simulate_loop
    from higs_cli.sim.scenarios import Scenario

    p, c = as_plant(plant), as_controller(controller)
    if sample_rate_hz is not None:
        implementation = replace(implementation or Implementation(), sample_rate_hz=float(sample_rate_hz))
    if isinstance(scenario, str):
        if p.ss is None:
            raise ArgumentError("plant", "simulation needs a state-space model (this plant has only FRD data)")
        rate = p.implementation.merged(c.implementation).merged(implementation).sample_rate_hz
        scenario = make_scenario(scenario, n_states=p.ss.n_states, n_inputs=p.ss.n_inputs,
                                 sample_rate_hz=rate if engine == "discrete" else None, **scenario_args)
    elif not isinstance(scenario, Scenario):
        raise ArgumentError("scenario", f"expected a Scenario or a scenario kind, got {type(scenario).__name__}")
    elif scenario_args:
        raise ArgumentError(next(iter(scenario_args)), "scenario arguments apply to a scenario kind, not a Scenario")
    return simulate_loop(p, c, scenario, engine=engine, implementation=implementation)


def describing_function(k_h: float, omega_h: float, omega: Any, *, sample_rate_hz: float | None = None) -> np.ndarray:
    """First-harmonic describing function of one HIGS, ``D(j omega)``.

    Parameters
    ----------
    k_h : float
        Gain (> 0).
    omega_h : float
        Integrator frequency (>= 0, rad/s).
    omega : array_like
        Frequencies, rad/s.
    sample_rate_hz : float, optional
        The describing function of the sampled (integrate-then-project) HIGS at this rate,
        computed from its periodic steady state; default: the continuous closed form.

    Returns
    -------
    numpy.ndarray
        Complex, the shape of ``omega``: ``Re D`` multiplies ``sin``, ``Im D`` ``cos`` of the output.
    """
    from higs_cli.freq.element import describing_function as df
    from higs_cli.freq.element import sampled_df

    if sample_rate_hz is None:
        return df(k_h, omega_h, omega)
    return sampled_df(k_h, omega_h, omega, sample_rate_hz)


def frequency_response(plant: Any, controller: Any, *, sampled: bool = False, points: int = 1500,
                       clearance: float = 0.1) -> Any:
    """The quasi-linear closed loop ``(I - G D)^-1 G`` of a plant with a HIGS, and its resonance peaks.

    Parameters
    ----------
    plant : Plant, StateSpace, str, control or scipy.signal system
        The plant (model, measured data, or both).
    controller : Controller, str or os.PathLike
        The controller.
    sampled : bool
        Use the sampled HIGS's describing function (needs a sample rate in the files).
    points : int
        Frequency points of the model grid.
    clearance : float
        Smallest acceptable distance of the eigenvalue loci of ``G D`` from 1.

    Returns
    -------
    FreqResult
        Open and closed loop per data source, peak table, eigenloci check (a describing-function
        argument, not a stability guarantee).
    """
    from higs_cli.freq.loop import frequency_response as loop_response

    return loop_response(as_plant(plant), as_controller(controller), sampled=sampled, points=points,
                         clearance=clearance)
