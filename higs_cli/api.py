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

    Examples
    --------
    >>> from higs_cli.api import as_plant
    >>> as_plant("chain2_collocated").ss.n_states       # a bundled name
    4
    >>> try:
    ...     as_plant(42)
    ... except ValueError as err:                        # every higs error is a ValueError
    ...     print(err)
    argument plant: expected a Plant, a StateSpace, ... got int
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

    Examples
    --------
    >>> from higs_cli.api import as_controller
    >>> c = as_controller("mems_2dof_paper")
    >>> c.type, c.k_h, c.omega_h
    ('multi_higs', (0.5617, 0.6003), (11516.0, 11560.0))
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
        ``verdict`` (``strictly_ni``, ``ni``, ``ni_within_precision``, ``undecided``, ``not_ni``),
        the checks with their numbers, violation bands, the independently checked NI-lemma
        certificate.

    Examples
    --------
    A collocated force/position chain is strictly NI; the same chain with position measured at
    the other mass is not:

    >>> import higs_cli
    >>> print(higs_cli.certify("chain2_collocated").verdict)
    strictly_ni
    >>> r = higs_cli.certify("noncollocated_chain2")
    >>> print(r.verdict)
    not_ni
    >>> r.to_dict()["verdict"] == r.verdict               # what ``higs certify --json`` writes
    True
    """
    from higs_cli.ni.core import certify as certify_plant

    return certify_plant(as_plant(plant))


def certify_family(plant_file: Any, controller: Any = None) -> Any:
    """Decide NI, or with ``controller`` the continuous loop certificate, for every member of a family.

    Parameters
    ----------
    plant_file : str or os.PathLike
        A plant file with a ``family:`` block (modal scale intervals or member files), or a bundled
        plant's name (docs/families.md).
    controller : Controller, str or os.PathLike, optional
        The controller (see :func:`as_controller`); without it, NI is decided for every member.

    Returns
    -------
    FamilyResult
        ``family_verdict`` (``certified``, ``not_certified``, ``undecided``, or
        ``certified_on_measured_band`` for measured members), the worst member found and its margin,
        the common multipliers and the largest certified scaling of the intervals.
    """
    from higs_cli.family import certify_family_loop, certify_family_ni, make_family
    from higs_cli.io.family_files import load_family

    fam = make_family(load_family(plant_file))
    return certify_family_ni(fam) if controller is None else certify_family_loop(fam, as_controller(controller))


def design(plant: Any, options: Any = None, *, family: Any = False, certify_result: Any = None,
           progress: Callable[[int, int, str], None] | None = None, **option_fields: Any) -> Any:
    """Design a HIGS controller: K_h from the stability LMI, omega_h from a simulated sweep.

    Parameters
    ----------
    plant : Plant, StateSpace, str, control or scipy.signal system
        The plant (see :func:`as_plant`); with ``family=True`` a plant file (or bundled name) with a
        ``family:`` block.
    options : DesignOptions, optional
        All options at once; default ``DesignOptions()``.
    family : bool or Family
        Robust design (docs/families.md, "Robust design"): ``True`` takes the family of the plant file's
        ``family:`` block, a :class:`~higs_cli.family.Family` (whose nominal plant is ``plant``) is used
        as given. K_h is the nominal design's, scaled until the family loop certificate holds; omega_h
        minimizes the worst-case settling over the members simulated (nominal, corners, 16 draws,
        seed 0); ``result.family`` holds the certificate, the spread and the worst member.
    certify_result : CertifyResult, optional
        Reuse a :func:`certify` result instead of certifying again.
    progress : callable(done, total, label), optional
        Called as the sweep advances.
    **option_fields
        Any :class:`~higs_cli.synthesis.DesignOptions` field, replacing the one in ``options``, e.g.
        ``ctrl_type="multi_higs"``, ``margin=0.1``, ``omega_h=(6000, 6000)``, ``force=True``;
        ``scenario`` may be a kind (``"pulse"`` or ``"step"``).

    Returns
    -------
    DesignResult
        The delivered controller (``result.controller``), the guarantees that hold for it, strongest
        first (``result.guarantees``, ``result.headline``), every figure of it from one run
        (``result.delivered``), the LMI margins and the sweep. For a plant that is not NI the K_h search
        runs inside the loop certificate's certified gain range (certified synthesis, docs/design.md).
        With ``family``, ``result.family`` is a :class:`~higs_cli.synthesis.family_design.FamilyDesign`
        and ``result.sweep`` the worst-case sweep over the members.
    """
    from higs_cli.sim.scenarios import Scenario
    from higs_cli.synthesis.core import design_controller
    from higs_cli.synthesis.options import DesignOptions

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
    if family is not False and family is not None:
        from higs_cli.synthesis.family_design import design_for_family

        fam = _design_family(plant, family)
        return design_for_family(fam, opts, certify_result=certify_result, progress=progress)
    return design_controller(as_plant(plant), opts, certify_result=certify_result, progress=progress)


def _design_family(plant: Any, family: Any) -> Any:
    """The Family of a robust design: the plant file's ``family:`` block (``family=True``) or ``family`` itself."""
    from higs_cli.family import Family, make_family

    if family is True:
        if not isinstance(plant, (str, os.PathLike)):
            raise ArgumentError("plant", "family=True reads the family: block of a plant file: expected a plant file "
                                f"or bundled name, got {type(plant).__name__} (or pass a Family as family)")
        from higs_cli.io.family_files import load_family

        return make_family(load_family(plant))
    if not isinstance(family, Family):
        raise ArgumentError("family", f"expected True or a Family, got {type(family).__name__}")
    nom, given = family.nominal, as_plant(plant)
    if given is not nom and (given.ss is None or nom.ss is None or not all(
            np.array_equal(getattr(given.ss, m), getattr(nom.ss, m)) for m in "ABCD")):
        raise ArgumentError("family", "its nominal plant is not the plant given (pass family.nominal as plant)")
    return family


def simulate(plant: Any, controller: Any, scenario: Any = None, *, engine: str = "discrete",
             sample_rate_hz: float | None = None, delay_samples: int | None = None,
             implementation: Implementation | None = None, progress: Callable[[str], None] | None = None,
             **scenario_args: Any) -> Any:
    """Simulate a plant open loop and with a HIGS controller on one scenario (what ``higs simulate`` runs).

    Parameters
    ----------
    plant : Plant, StateSpace, str, control or scipy.signal system
        The plant (see :func:`as_plant`); it needs a state-space model.
    controller : Controller, str or os.PathLike
        The controller (see :func:`as_controller`).
    scenario : Scenario or str, optional
        A :class:`~higs_cli.sim.scenarios.Scenario`, or its kind: ``pulse`` (the reference experiment),
        ``step``, ``sine``, ``chirp``, ``file`` or ``initial``. Default: the scenario the controller was
        designed on (its file's ``design.scenario``), else ``pulse``; a kind equal to the designed one
        takes its parameters as defaults too.
    engine : str
        ``discrete`` (the sampled controller, needs a sample rate) or ``continuous`` (exact hybrid loop).
    sample_rate_hz : float, optional
        The controller's sample rate, overriding the plant's and controller's ``implementation``.
    delay_samples : int, optional
        The computation delay in samples, overriding the files' value.
    implementation : Implementation, optional
        Sample rate, computation delay and output limit, overriding the files' values.
    progress : callable(message), optional
        Called with progress messages of long runs.
    **scenario_args
        With a scenario kind: ``duration``, ``amplitude``, ``frequency_hz``, ``duty``, ``f1_hz``
        (chirp end; default 1.5x the plant's highest mode, below a quarter of the sample rate),
        ``start_s``, ``input_file``, ``x0``, ``channels`` (1-based plant inputs).

    Returns
    -------
    SimResult
        Open- and closed-loop trajectories, metrics per output, invariants, DC-gain change; for an
        ``initial`` run also the NI storage and the loop certificate's W along the run.
    """
    from higs_cli.sim.engine import simulate as simulate_loop

    p, c = as_plant(plant), as_controller(controller)
    override = implementation_override(implementation, sample_rate_hz, delay_samples)
    sc, _origin = experiment_scenario(p, c, scenario, engine=engine, implementation=override, **scenario_args)
    Y = loop_cert = None
    if sc.kind == "initial":  # the storage functions checked along an input-free run
        from higs_cli.loop.core import certificate_for_run

        Y = _ni_certificate(p)
        loop_cert = certificate_for_run(p, c, engine, override)
    return simulate_loop(p, c, sc, engine=engine, implementation=override, certificate_Y=Y, progress=progress,
                         loop_certificate=loop_cert)


def implementation_override(implementation: Implementation | None, sample_rate_hz: float | None,
                            delay_samples: int | None) -> Implementation | None:
    """``implementation`` with a sample rate and / or delay set over it (None when nothing is overridden).

    Parameters
    ----------
    implementation : Implementation, optional
        The override given as one object.
    sample_rate_hz : float, optional
        A sample rate, Hz.
    delay_samples : int, optional
        A computation delay, samples.

    Returns
    -------
    Implementation or None
        What replaces the files' implementation fields.
    """
    if sample_rate_hz is None and delay_samples is None:
        return implementation
    return (implementation or Implementation()).merged(Implementation(
        sample_rate_hz=None if sample_rate_hz is None else float(sample_rate_hz),
        delay_samples=None if delay_samples is None else int(delay_samples)))


def _ni_certificate(plant: Plant) -> Any:
    """The plant's NI certificate Y for the storage check (None when certify finds none or fails)."""
    from higs_cli.ni import certify as certify_plant

    try:
        cert = getattr(certify_plant(plant), "certificate", None)
    except Exception:  # noqa: BLE001 - the storage check is an extra; a certify failure must not stop the run
        return None
    return None if cert is None else getattr(cert, "Y", None)


def experiment_scenario(plant: Plant, controller: Controller, scenario: Any = None, *, engine: str = "discrete",
                        implementation: Implementation | None = None, **scenario_args: Any) -> tuple[Any, str]:
    """The scenario :func:`simulate` runs, and where its defaults came from ("" for the built-in ones).

    Parameters
    ----------
    plant : Plant
        The plant (with a state-space model).
    controller : Controller
        The controller; its ``design.scenario`` (``controller.extra["scenario"]``) gives the defaults.
    scenario : Scenario, str or None
        A scenario, a kind, or None (the designed scenario, else ``pulse``).
    engine : str
        The engine of the run (``discrete`` bounds the chirp end by the sample rate).
    implementation : Implementation, optional
        Overrides of the files' implementation.
    **scenario_args
        As :func:`simulate`.

    Returns
    -------
    tuple of (Scenario, str)
        The scenario and a sentence naming the origin of its parameters.
    """
    from higs_cli.sim.scenarios import Scenario, make_scenario

    if isinstance(scenario, Scenario):
        if scenario_args:
            raise ArgumentError(next(iter(scenario_args)), "scenario arguments apply to a scenario kind, not a Scenario")
        return scenario, ""
    if scenario is not None and not isinstance(scenario, str):
        raise ArgumentError("scenario", f"expected a Scenario or a scenario kind, got {type(scenario).__name__}")
    if plant.ss is None:
        raise ArgumentError("plant", "simulation needs a state-space model (this plant has only FRD data)")
    kind, defaults, origin = _designed_scenario(scenario, controller)
    rate = plant.implementation.merged(controller.implementation).merged(implementation).sample_rate_hz
    rate = rate if engine == "discrete" else None
    args = dict(scenario_args)
    for key, field_name in (("duration", "duration_s"), ("amplitude", "amplitude"), ("frequency_hz", "frequency_hz"),
                            ("duty", "duty"), ("start_s", "start_s")):
        v = defaults.get(field_name)
        if args.get(key) is None and isinstance(v, (int, float)) and not isinstance(v, bool):
            args[key] = float(v)
    if kind == "chirp" and args.get("f1_hz") is None:
        args["f1_hz"] = default_chirp_end_hz(plant.ss.A, rate, args.get("frequency_hz") or 10.0)
    return make_scenario(kind, n_states=plant.ss.n_states, n_inputs=plant.ss.n_inputs, sample_rate_hz=rate,
                         **args), origin


def _designed_scenario(kind: str | None, controller: Controller) -> tuple[str, dict, str]:
    """(kind, default parameters, origin): the controller file's design.scenario when it applies."""
    rec = (controller.extra or {}).get("scenario") if isinstance(controller.extra, dict) else None
    if not isinstance(rec, dict) or rec.get("kind") not in ("pulse", "step"):
        return kind or "pulse", {}, ""
    if kind is None or kind == rec["kind"]:
        from higs_cli.numbers import num

        parts = ", ".join(f"{k} {num(rec[k])}" for k in ("frequency_hz", "duration_s", "amplitude") if k in rec)
        return rec["kind"], rec, f"{rec['kind']} from the controller file's design.scenario ({parts})"
    return kind, {}, ""


def default_chirp_end_hz(A: Any, sample_rate_hz: float | None, f0_hz: float) -> float:
    """Chirp end frequency: 1.5x the plant's highest mode, kept below a quarter of the sample rate.

    Parameters
    ----------
    A : array_like
        The plant's state matrix.
    sample_rate_hz : float or None
        The sampled controller's rate (None: continuous).
    f0_hz : float
        The chirp's start; the end is at least twice it.

    Returns
    -------
    float
        The end frequency, Hz.
    """
    lam = np.linalg.eigvals(np.asarray(A, float)) if np.size(A) else np.zeros(0)
    modes = np.abs(lam[np.abs(lam.imag) > 1e-9 * np.maximum(np.abs(lam), 1.0)]) / (2 * np.pi)
    f_top = float(modes.max()) if modes.size else 1000.0
    f1 = 1.5 * f_top
    if sample_rate_hz:
        f1 = min(f1, 0.25 * float(sample_rate_hz))
    return float(max(f1, 2.0 * f0_hz))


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

    Examples
    --------
    ``D -> k_h`` well below ``omega_h / k_h``; at ``k_h omega = omega_h`` (switching angle
    ``pi / 2``) the closed form is ``(k_h / pi) (pi/2 + 1 + j (1 - pi/2))``; far above, the Clegg
    limit, magnitude ``1.619 omega_h / omega`` and phase ``-38.146`` degrees:

    >>> import numpy as np
    >>> import higs_cli
    >>> D = higs_cli.describing_function(k_h=1.0, omega_h=100.0, omega=[0.01, 100.0, 1e7])
    >>> print(f"{D[0].real:.6f} {D[1].real:.6f} {D[1].imag:.6f}")
    1.000000 0.818310 -0.181690
    >>> print(f"{abs(D[2]) * 1e7 / 100.0:.3f} {np.angle(D[2], deg=True):.3f}")
    1.619 -38.146
    """
    from higs_cli.freq.element import describing_function as df
    from higs_cli.freq.element import sampled_df

    if sample_rate_hz is None:
        return df(k_h, omega_h, omega)
    return sampled_df(k_h, omega_h, omega, sample_rate_hz)


def frequency_response(plant: Any, controller: Any, *, engine: str | None = None, points: int = 1500,
                       clearance: float = 0.1, sampled: bool | None = None) -> Any:
    """The quasi-linear closed loop ``(I - G D)^-1 G`` of a plant with a HIGS, and its resonance peaks.

    Parameters
    ----------
    plant : Plant, StateSpace, str, control or scipy.signal system
        The plant (model, measured data, or both).
    controller : Controller, str or os.PathLike
        The controller.
    engine : str, optional
        ``discrete``: the sampled HIGS's describing function (with ZOH and delay) at the
        implementation's sample rate; ``continuous``: the continuous HIGS. Default: ``discrete`` when
        the files give a sample rate, as ``higs freq`` and :func:`simulate`.
    points : int
        Frequency points of the model grid.
    clearance : float
        Smallest acceptable distance of the eigenvalue loci of ``G D`` from 1.
    sampled : bool, optional
        Deprecated spelling of ``engine`` (True: ``discrete``).

    Returns
    -------
    FreqResult
        Open and closed loop per data source, peak table, eigenloci check (a describing-function
        argument, not a stability guarantee).
    """
    from higs_cli.freq.loop import frequency_response as loop_response

    p, c = as_plant(plant), as_controller(controller)
    if engine not in (None, "continuous", "discrete"):
        raise ArgumentError("engine", f"expected continuous or discrete, got {engine!r}")
    if sampled is not None:
        if engine is not None and (engine == "discrete") != bool(sampled):
            raise ArgumentError("sampled", f"contradicts engine={engine!r}")
        engine = "discrete" if sampled else "continuous"
    if engine is None:
        engine = "discrete" if p.implementation.merged(c.implementation).sample_rate_hz else "continuous"
    return loop_response(p, c, sampled=engine == "discrete", points=points, clearance=clearance)
