"""``higs design PLANT --fit``: design on the fitted NI model, then look at the loop on the data too."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable

from higs_cli.errors import InputError, NegativeResult
from higs_cli.plant import Plant
from higs_cli.verdicts import is_ni


@dataclass(frozen=True)
class FitDesign:
    """The design on the fitted model, the fit, and the quasi-linear loop on model and data."""

    design: Any          # DesignResult (guarantee "fitted_model")
    fit: Any             # FitResult
    loop: Any            # FreqResult with a "model" and an "frd" response
    loop_certificate: dict[str, Any] | None = None  # the loop certificate on the model and on the data

    def peak_rows(self) -> list[dict[str, Any]]:
        """One row per source and channel: open/closed-loop peak and reduction (dB)."""
        return [{"source": r.source, **p.to_dict()} for r in self.loop.responses for p in r.peaks]

    def to_dict(self) -> dict[str, Any]:
        return {"fit": self.fit.to_dict(), "quasi_linear_loop": {"note": self.loop.note, "peaks": self.peak_rows(),
                "eigenloci": {r.source: r.eigenloci.to_dict() for r in self.loop.responses}},
                "loop_certificate_model_vs_data": self.loop_certificate}


def loop_certificates(model: Plant, data: Plant, controller: Any) -> dict[str, Any] | None:
    """The loop certificate's verdict on the fitted model and its frequency condition on the data.

    None when the controller type has no loop certificate (cascade) or the module is absent.
    """
    try:
        from higs_cli.loop import certify_loop
    except ImportError:
        return None
    from higs_cli.errors import HigsError

    out: dict[str, Any] = {}
    for key, plant in (("model", model), ("data", data)):
        try:
            c = certify_loop(plant, controller, engine="continuous", gain_range=False)
        except HigsError as exc:
            out[key] = {"verdict": None, "reason": str(exc)}
            continue
        out[key] = {"verdict": c.verdict, "spr_margin": c.spr_margin, "at_rad_s": c.spr_margin_at_rad_s,
                    "reason": c.reason}
    return out


def design_on_fit(plant: Plant, options: Any, *, fit_options: dict[str, Any] | None = None,
                  progress: Callable[[int, int, str], None] | None = None) -> FitDesign:
    """Fit an NI model to ``plant.frd``, design on it, and evaluate the DF loop on model and data.

    Raises
    ------
    InputError
        The plant has no FRD data.
    NegativeResult
        The fitted model is not certified NI (then no guarantee can be stated).
    """
    from higs_cli.fit import fit_frd
    from higs_cli.freq.loop import frequency_response
    from higs_cli.synthesis import design_controller as design

    if plant.frd is None:
        raise InputError(plant.source_file or plant.name, "frd", "missing: designing on a fit needs measured data")
    fit = fit_frd(plant.frd, name=f"{plant.name}_fit", **(fit_options or {}))
    if not is_ni(fit.certify.verdict):
        raise NegativeResult(f"{plant.name}: the fitted model is certified {fit.certify.verdict}, not NI; "
                             "no design with a guarantee")
    model = Plant(name=fit.plant.name, ss=fit.plant.ss, description=fit.plant.description,
                  inputs=plant.inputs, outputs=plant.outputs, implementation=plant.implementation,
                  source_file=plant.source_file)
    res = design(model, options, certify_result=fit.certify, progress=progress)
    loop = frequency_response(replace(model, frd=plant.frd), res.controller)
    frd_rows = [p for r in loop.responses if r.source == "frd" for p in r.peaks]
    worst = min((p.reduction_db for p in frd_rows), default=float("nan"))
    m = fit.misfit
    notes = list(res.notes) + [
        f"designed on the NI model fitted to the data ({fit.method}, order {fit.order}, median misfit "
        f"{m['median_rel']:.3g}, max {m['max_rel']:.3g}); certify on the model: {fit.certify.verdict}",
        f"quasi-linear (describing-function) loop on the measured data: worst peak reduction {worst:.1f} dB "
        "(a first-harmonic argument, not a guarantee)"]
    warnings = list(res.warnings)
    if fit.data_not_ni_bands:
        bands = ", ".join(f"{b['lo_rad_s']:.4g}-{b['hi_rad_s']:.4g} rad/s" for b in fit.data_not_ni_bands)
        warnings.append(f"the data are not NI in {bands}: the fitted NI model differs from them there, and the "
                        "guarantee is for the model only")
    certs = loop_certificates(model, Plant(name=f"{plant.name}_data", frd=plant.frd), res.controller) \
        if res.controller.type in ("higs", "multi_higs") else None
    if certs is not None:
        notes.append("loop certificate (every omega_h): on the fitted model "
                     f"{certs['model']['verdict']}; its frequency condition on the measured data "
                     f"{certs['data']['verdict']}")
    from higs_cli.synthesis.result import fitted_guarantee

    guarantee = fitted_guarantee(res.guarantee)
    res = replace(res, guarantee=guarantee, notes=tuple(notes), warnings=tuple(warnings),
                  plant=plant.name)
    return FitDesign(res, fit, loop, certs)
