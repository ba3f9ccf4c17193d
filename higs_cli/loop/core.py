"""`certify_loop`: is the loop of this plant with this HIGS stable, for every omega_h?

Functional core: no printing, no file I/O. Bad input raises :class:`higs_cli.errors.InputError`.
"""

from __future__ import annotations

import numpy as np

from higs_cli.controller import Controller
from higs_cli.errors import ArgumentError, InputError
from higs_cli.loop.problem import LoopData, loop_data
from higs_cli.loop.result import THEOREM, LoopCertificate
from higs_cli.ni.result import Check
from higs_cli.plant import Implementation, Plant
from higs_cli.verdicts import LoopVerdict

ENGINES = ("continuous", "discrete")


def default_engine(plant: Plant, controller: Controller | None = None) -> str:
    """``discrete`` when the plant (or controller) names a sample rate, else ``continuous``."""
    imp = plant.implementation.merged(controller.implementation if controller is not None else None)
    return "discrete" if imp.sample_rate_hz is not None and plant.ss is not None else "continuous"


def _validate(plant: Plant, controller: Controller) -> np.ndarray:
    if controller.type == "cascade_higs":
        raise InputError(controller.name or "controller", "controller.type", "the loop certificate covers higs and "
                         "multi_higs (one HIGS per channel), not cascade_higs")
    p, m = plant.shape
    if p != m:
        raise InputError(plant.source_file or plant.name, "state_space",
                         f"the loop certificate needs a square plant (got {p} outputs x {m} inputs)")
    k_h = np.asarray(controller.k_h, float)
    if k_h.size != m:
        raise InputError(controller.name or "controller", "controller.k_h",
                         f"expected {m} gains (one per plant channel), got {k_h.size}")
    if not np.all(k_h > 0):
        raise InputError(controller.name or "controller", "controller.k_h", "expected positive gains")
    return k_h


FIXED_OMEGA_FACTORS = (0.5, 1.0, 1.5, 2.0, 3.0, 5.0, 10.0)  # scales tried, times the omega_h-free range


def certify_loop(plant: Plant, controller: Controller, *, engine: str | None = None,
                 implementation: Implementation | None = None, gain_range: bool = True,
                 omega_h_range: tuple[np.ndarray, np.ndarray] | None = None) -> LoopCertificate:
    """Certify the closed loop of ``plant`` with the HIGS ``controller`` (every omega_h at once).

    Parameters
    ----------
    plant, controller
        A square plant with a strictly proper model (or FRD data only), and a ``higs`` or
        ``multi_higs`` controller whose ``k_h`` has one gain per channel.
    engine : {"continuous", "discrete"}, optional
        The loop to certify: the continuous HIGS loop, or the sampled loop the device runs (exact
        ZOH, ``delay_samples``, integrate-then-project). Default: :func:`default_engine`.
    implementation
        Overrides the plant's and controller's implementation block (sample rate, delay, limit).
    gain_range
        Also compute the largest certified scale c of K_h (bisection).
    omega_h_range
        ``(lo, hi)`` per channel (rad/s): also the certificate for integrator frequencies in that range
        (continuous engine; :mod:`higs_cli.loop.fixed_omega`), in ``fixed_omega_h``, checked at K_h
        and at the scales ``FIXED_OMEGA_FACTORS`` times the omega_h-free range.

    Returns
    -------
    LoopCertificate
        ``verdict`` is ``certified``, ``not_certified`` or, for FRD-only plants,
        ``certified_on_measured_band`` (never ``certified``).
    """
    k_h = _validate(plant, controller)
    if engine is not None and engine not in ENGINES:
        raise ArgumentError("engine", f"expected one of {', '.join(ENGINES)}, got {engine!r}")
    if plant.ss is None:
        if engine == "discrete":
            raise InputError(plant.source_file or plant.name, "state_space", "the sampled-loop certificate needs "
                             "a state-space model (the plant has FRD data only)")
        return _frd_certificate(plant, k_h)
    data = loop_data(plant.ss, plant.source_file or plant.name)
    engine = engine or default_engine(plant, controller)
    if omega_h_range is not None and engine == "discrete":
        raise ArgumentError("omega_h_range", "the fixed-omega_h certificate is for the continuous engine only")
    if engine == "continuous":
        from higs_cli.loop.certify_continuous import continuous_certificate

        cert = continuous_certificate(plant, data, k_h, gain_range)
        if omega_h_range is None:
            return cert
        return _with_fixed_omega(cert, data, k_h, omega_h_range)
    imp = plant.implementation.merged(controller.implementation).merged(implementation)
    if imp.sample_rate_hz is None or not imp.sample_rate_hz > 0:
        raise InputError(plant.source_file or plant.name, "implementation.sample_rate_hz",
                         "the sampled-loop certificate needs a sample rate (a positive number, Hz)")
    from higs_cli.loop.certify_discrete import discrete_certificate

    return discrete_certificate(plant, data, k_h, imp, gain_range)


def _with_fixed_omega(cert: LoopCertificate, data: LoopData, k_h: np.ndarray,
                      omega_h_range: tuple[np.ndarray, np.ndarray]) -> LoopCertificate:
    import dataclasses

    from higs_cli.loop.fixed_omega import certify_fixed_omega

    lo, hi = (np.broadcast_to(np.asarray(v, float), (data.m,)).copy() for v in omega_h_range)
    if not (np.all(lo > 0) and np.all(hi >= lo) and np.all(np.isfinite(hi))):
        raise ArgumentError("omega_h_range", f"expected 0 < lo <= hi (rad/s), got {lo.tolist()}, {hi.tolist()}")
    base = cert.certified_gain_scale or 1.0
    cap = cert.gain_mode_limit_scale if cert.gain_mode_limit_scale is not None else np.inf
    scales = tuple(sorted({float(base * f) for f in FIXED_OMEGA_FACTORS if base * f < cap} - {1.0}))
    return dataclasses.replace(cert, fixed_omega_h=certify_fixed_omega(data, k_h, lo, hi, scales))


def _frd_certificate(plant: Plant, k_h: np.ndarray) -> LoopCertificate:
    from higs_cli.loop.frd import frd_multipliers

    assert plant.frd is not None
    tau, nu, t, lam, at = frd_multipliers(plant.frd, k_h)
    ok = t > 0 and lam > 0
    w = plant.frd.omega_rad_s
    checks = (Check("He Z(jw) > 0 at the measured points", bool(ok), lam,
                    f"{w.size} points, {w[0]:.4g}..{w[-1]:.4g} rad/s; smallest at {at:.6g} rad/s"),)
    verdict = LoopVerdict.CERTIFIED_ON_MEASURED_BAND if ok else LoopVerdict.NOT_CERTIFIED
    reason = ("measured data show He Z > 0 only at their points inside their band; outside it and between "
              "points nothing is known, and no Lyapunov matrix can be built without a model") if ok else \
        "He Z(jw) is not positive at every measured point for any diagonal multipliers"
    return LoopCertificate(plant.name, verdict, "continuous", tuple(map(float, k_h)), tuple(map(float, tau)),
                           tuple(map(float, nu)), lam, at, None, None, checks, None, None, reason,
                           THEOREM["continuous"] + " (frequency test on measured data only)")


def certificate_for_run(plant, controller, engine: str, implementation=None):
    """The loop certificate of the loop a run simulates (same engine, sample rate and delay), or None
    when it does not apply (cascade, D != 0, pole at the origin, FRD) or the loop is not certified."""
    if controller.type == "cascade_higs" or plant.ss is None:
        return None
    try:
        cert = certify_loop(plant, controller, engine=engine, implementation=implementation, gain_range=False)
    except InputError:
        return None
    return cert if cert.certified else None
