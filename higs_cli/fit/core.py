"""``fit_frd``: an NI state-space model from measured frequency-response data."""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from higs_cli.errors import ArgumentError, InputError, NegativeResult
from higs_cli.fit.diagnostics import misfit_summary, not_ni_bands, point_misfit
from higs_cli.fit.modal import ModalModel, evaluate, fit_modal_residues, to_state_space, truncate_rank
from higs_cli.fit.result import FitPole, FitResult
from higs_cli.fit.select import count_peaks, low_frequency_behaviour, min_points, select_band
from higs_cli.fit.vf import VFResult, initial_poles, split_poles, vector_fit
from higs_cli.plant import FrequencyData, Plant

METHODS = ("modal", "kyp")
SATURATION = 1.25     # order rule: smallest mode count within this factor of the best VF misfit
MISFIT_FLOOR = 1e-6   # order rule: misfits below this (noise-free data, round-off) count as equal
IMPROVEMENT = 1.1     # order rule: stop adding modes after two steps that improve the misfit < 10 %
MAX_EXTRA_MODES = 40  # order rule: at most this many modes above the peak count
SEARCH_ITERATIONS = 30  # VF iterations per candidate count (the chosen one is then run to convergence)
NEGLIGIBLE = 1.0      # terms contributing less than this x noise (relative to the data) anywhere are dropped
LOSSLESS_ZETA = 0.05  # modes below this damping are tested for zeta = 0 ...
LOSSLESS_NOISE = 5.0  # ... and are lossless when j(G - G*) near them is below 5x the noise level
RANK_NOISE = 1.0      # residue directions below this x noise (relative to the mode's largest) are dropped

ORDER_RULE = (f"modes = the smallest count whose vector-fitting weighted relative rms misfit is within "
              f"{SATURATION:g}x of the best one tried; counts are tried upward from the number of resonance "
              f"peaks of sigma_max(G) (3 dB prominence) until two successive extra modes each improve the "
              f"misfit by less than {100 * (IMPROVEMENT - 1):.0f} % (misfits below {MISFIT_FLOOR:g} count as equal)")


def fit_frd(frd: FrequencyData, *, modes: int | None = None, order: int | None = None, method: str = "modal",
            band: tuple[float, float] | None = None, name: str = "fitted",
            progress: Callable[[int, int, float], None] | None = None,
            feedthrough: bool = False) -> FitResult:
    """Fit a negative-imaginary state-space model to frequency-response data.

    Parameters
    ----------
    frd : FrequencyData
        ``omega_rad_s`` (nf,) and ``response`` (nf, p, m).
    modes : int, optional
        Number of second-order modes. Default: the order rule (``ORDER_RULE``).
    order : int, optional
        Total number of common poles (2 per mode, 1 per real pole); an odd order adds one real pole.
    method : {"modal", "kyp"}
        ``modal``: NI by construction (PSD residues). ``kyp``: general residues with the NI lemma.
    band : (lo_rad_s, hi_rad_s), optional
        Fit only the data inside this band (it must lie inside the data).
    name : str
        Name of the fitted plant.
    progress : callable(iteration, total, rms), optional
        Called after every vector-fitting iteration.
    feedthrough : bool
        Fit a symmetric constant ``D`` as well (default ``D = 0``).

    Returns
    -------
    FitResult

    Raises
    ------
    InputError
        Unknown method, non-square data, a band outside the data, fewer points than parameters.
    NegativeResult
        Data whose low-frequency end shows a single pole at the origin (no NI modal term fits it).
    """
    with _one_blas_thread():
        return _fit(frd, modes, order, method, band, name, progress, feedthrough)


def _one_blas_thread():
    """Limit BLAS to one thread while fitting: vector fitting runs thousands of small QR
    factorizations, which multi-threaded BLAS slows down (badly on a loaded host)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a dependency, but a missing one only costs speed
        import contextlib

        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def _fit(frd: FrequencyData, modes: int | None, order: int | None, method: str, band: tuple[float, float] | None,
         name: str, progress: Callable | None, feedthrough: bool) -> FitResult:
    t_start = time.perf_counter()
    src = frd.source or "frd"
    if method not in METHODS:
        raise ArgumentError("method", f"expected one of {', '.join(METHODS)}, got {method!r}")
    w_all = np.asarray(frd.omega_rad_s, float)
    H_all = np.asarray(frd.response, complex)
    _, p, m = H_all.shape
    if p != m:
        raise InputError(src, "frd.response", f"the {method} NI fit needs square data (outputs = inputs), got {p}x{m}")
    mask = select_band(w_all, band, src)
    w, H = w_all[mask], H_all[mask]
    n_modes, n_real = _requested(modes, order, src)
    behaviour = low_frequency_behaviour(w, H)
    if behaviour == "integrator":
        raise NegativeResult(f"{src}: the data fall as 1/w with phase -90 deg at the low end (a single pole at "
                             "s = 0): no NI modal term models it; fit a band above the integrator (band)")
    rigid = behaviour == "rigid_body"
    weight = 1.0 / np.maximum(np.linalg.norm(H, axis=(1, 2)), 1e-300)
    notes: list[str] = []
    if rigid:
        notes.append("the data fall as 1/w^2 with G real and negative at the low end: a rigid-body term "
                     "R_0/s^2 (double pole at the origin, R_0 >= 0) is fitted")
    if n_modes is None:
        vf, n_modes, tried = _choose_modes(w, H, weight, rigid, progress, src)
        rule = ORDER_RULE + f" (tried {', '.join(f'{k}: {r:.3g}' for k, r in tried)})"
    else:
        need = min_points(2 * n_modes + n_real, rigid)
        if w.size < need:
            raise InputError(src, "frd.omega_rad_s", f"{w.size} points in the band, but {2 * n_modes + n_real} poles "
                                                     f"need at least {need}")
        vf = vector_fit(w, H, initial_poles(w[0], w[-1], n_modes, n_real), weight=weight, rigid_body=rigid,
                        progress=progress, pole_channels="upper")
        rule = "modes given" if order is None else "order given"
    t_vf = time.perf_counter() - t_start
    model = _initial_model(vf, p, rigid)
    noise = float(np.median(point_misfit(vf.model, H)))
    bands = not_ni_bands(w, H, vf.model, None)
    fit_weight = _ni_weight(w, weight, bands, min_points(0, rigid) + model.freq.size + model.real.size)
    if fit_weight is not weight:
        notes.append("the NI residues are fitted on the points where the data are NI (bands where they are "
                     "not are listed with what NI costs there)")
    if method == "modal":
        model = _modal_residues(w, H, fit_weight, model, noise, feedthrough, notes)
        ss = to_state_space(model)
        Gm = evaluate(model, w_all)
    else:
        from higs_cli.fit.kyp import fit_kyp

        ss, kyp_notes = fit_kyp(w, H, fit_weight, vf, rigid=rigid, feedthrough=feedthrough)
        notes += kyp_notes
        from higs_cli.lti import freqresp

        Gm = freqresp(ss, w_all)
    if ss.n_states == 0:
        raise NegativeResult(f"{src}: no NI model: every residue of the NI fit is zero (the data look like the "
                             "negative of an NI system; check the sign of the measurement)")
    t_res = time.perf_counter() - t_start - t_vf
    from higs_cli.ni import certify

    cert = certify(Plant(name=name, ss=ss))
    t_cert = time.perf_counter() - t_start - t_vf - t_res
    Gu = np.full_like(H_all, np.nan)
    Gu[mask] = vf.model
    misfit = misfit_summary(w_all, H_all, Gm, mask)
    bands = not_ni_bands(w, H, vf.model, Gm[mask])
    plant = Plant(name=name, ss=ss, frd=frd,
                  description=f"NI model fitted by higs fit ({method}) to {src}", source_file="")
    poles = _poles(model) if method == "modal" else _poles(_initial_model(vf, p, rigid), all_terms=True)
    order = sum(1 if f.kind == "real" else 2 for f in poles)
    return FitResult(plant=plant, method=method, order=order, poles=poles, misfit=misfit, data_not_ni_bands=bands, certify=cert,
                     order_rule=rule, vf={"iterations": vf.iterations, "converged": vf.converged, "rms_rel": vf.rms_rel,
                                          "points": int(w.size), "band_rad_s": [float(w[0]), float(w[-1])]},
                     notes=tuple(notes), model_response=Gm, unconstrained_response=Gu,
                     timings_s={"vector_fitting": t_vf, "residues": t_res, "certify": t_cert})


def _modal_residues(w: np.ndarray, H: np.ndarray, weight: np.ndarray, model: ModalModel, noise: float,
                    feedthrough: bool, notes: list[str]) -> ModalModel:
    """Lossless decision, PSD residues, then the terms and directions the data do not support removed."""
    model, lossless = _decide_lossless(w, H, noise, model)
    if lossless:
        notes.append(f"{lossless} mode(s) fitted as lossless (zeta = 0): the data show no dissipation near "
                     f"them (j(G - G*) below {LOSSLESS_NOISE:g}x the noise level)")
    model = fit_modal_residues(w, H, weight, model, feedthrough=feedthrough)
    model, gone = _drop_negligible(w, H, model, NEGLIGIBLE * max(noise, 1e-6))
    if gone:
        notes.append(f"{gone} term(s) whose contribution stays below {NEGLIGIBLE:g}x the noise level at every "
                     "point dropped (spurious poles of the vector fit)")
        model = fit_modal_residues(w, H, weight, model, feedthrough=feedthrough)
    if model.p > 1:
        model, cut = truncate_rank(model, RANK_NOISE * max(noise, 1e-6))
        if cut:
            notes.append(f"{cut} residue direction(s) below {RANK_NOISE:g}x the noise level relative to their "
                         "mode dropped (fewer states; the model stays NI)")
    return model


def _ni_weight(w: np.ndarray, weight: np.ndarray, bands: list[dict], need: int) -> np.ndarray:
    """``weight`` with the points inside the not-NI bands removed (unless too few would remain)."""
    if not bands:
        return weight
    keep = np.ones(w.size, bool)
    for b in bands:
        keep &= ~((w >= b["lo_rad_s"]) & (w <= b["hi_rad_s"]))
    if keep.sum() < need:
        return weight
    return np.where(keep, weight, 0.0)


def _requested(modes: int | None, order: int | None, src: str) -> tuple[int | None, int]:
    if modes is not None and order is not None:
        raise ArgumentError("order", "give modes or order, not both")
    if order is not None:
        if int(order) != order or order < 1:
            raise ArgumentError("order", f"expected a positive integer, got {order!r}")
        return int(order) // 2, int(order) % 2
    if modes is not None:
        if int(modes) != modes or modes < 1:
            raise ArgumentError("modes", f"expected a positive integer, got {modes!r}")
        return int(modes), 0
    return None, 0


def _choose_modes(w: np.ndarray, H: np.ndarray, weight: np.ndarray, rigid: bool,
                  progress: Callable | None, src: str) -> tuple[VFResult, int, list[tuple[int, float]]]:
    first = max(1, count_peaks(w, H))
    cap = max(0, (w.size - min_points(0, rigid)) // 2)
    if cap < 1:
        raise InputError(src, "frd.omega_rad_s", f"{w.size} points in the band: too few for even one mode "
                                                 f"(need {min_points(2, rigid)})")
    k = min(first, cap)
    fits: list[tuple[int, VFResult]] = []
    while k <= min(cap, first + MAX_EXTRA_MODES):
        def prog(it: int, total: int, rms: float, i=len(fits)) -> None:
            if progress is not None:
                progress(i * total + it, (i + 1) * total, rms)

        start = initial_poles(w[0], w[-1], k) if not fits else _one_more(w, H, weight, fits[-1][1])
        fits.append((k, vector_fit(w, H, start, weight=weight, rigid_body=rigid,
                                   progress=prog, iterations=SEARCH_ITERATIONS, tol=1e-6, pole_channels="upper")))
        r = [f.rms_rel for _, f in fits]
        r = [max(v, MISFIT_FLOOR) for v in r]
        if len(r) >= 3 and r[-1] > r[-2] / IMPROVEMENT and r[-2] > r[-3] / IMPROVEMENT:
            break
        k += 1
    best = max(min(f.rms_rel for _, f in fits), MISFIT_FLOOR)  # noise-free data: round-off is no signal
    k, vf = next((k, f) for k, f in fits if f.rms_rel <= SATURATION * best)
    if not vf.converged:  # the search used few iterations: finish this one from where it stopped
        vf = vector_fit(w, H, vf.poles, weight=weight, rigid_body=rigid, pole_channels="upper")
    return vf, k, [(k, f.rms_rel) for k, f in fits]


def _one_more(w: np.ndarray, H: np.ndarray, weight: np.ndarray, prev: VFResult) -> np.ndarray:
    """Warm start for one more mode: the previous poles plus a pair where the previous fit's weighted
    error is largest (real part -Im/100, as in the cold start)."""
    err = np.linalg.norm(weight[:, None, None] * (prev.model - H), axis=(1, 2))
    b = float(w[int(np.argmax(err))])
    return np.concatenate([prev.poles, [-b / 100 + 1j * b, -b / 100 - 1j * b]])


def _initial_model(vf: VFResult, p: int, rigid: bool) -> ModalModel:
    upper, real = split_poles(vf.poles)
    freq = np.abs(upper)
    zeta = np.clip(-upper.real / np.maximum(freq, 1e-300), 0.0, None)
    a = -real
    a = a[a > 0]
    return ModalModel(freq=freq, zeta=zeta, R_modes=np.zeros((freq.size, p, p)), real=a,
                      R_real=np.zeros((a.size, p, p)), rigid=np.zeros((p, p)) if rigid else None,
                      D=np.zeros((p, p)))


def _decide_lossless(w: np.ndarray, H: np.ndarray, noise: float, model: ModalModel) -> tuple[ModalModel, int]:
    """Set zeta = 0 for each lightly damped mode near which the data show no dissipation.

    Near a damped mode the largest |eigenvalue| of j(G - G*) is a sizeable fraction of ||G|| (the
    imaginary part dominates at resonance, whatever the residue's sign); for lossless data it is noise. A mode with
    zeta < LOSSLESS_ZETA is lossless when, over the points within +-5 % of its frequency, that
    fraction stays below LOSSLESS_NOISE times the noise level estimated by the unconstrained fit.
    """
    from dataclasses import replace

    Hm = 1j * (H - np.conj(np.swapaxes(H, 1, 2)))
    lam = np.abs(np.linalg.eigvalsh(0.5 * (Hm + np.conj(np.swapaxes(Hm, 1, 2))))).max(axis=1)
    rel = lam / np.maximum(np.linalg.norm(H, ord=2, axis=(1, 2)), 1e-300)
    z = model.zeta.copy()
    count = 0
    for k, (wk, zk) in enumerate(zip(model.freq, model.zeta)):
        near = np.abs(w - wk) <= 0.05 * wk
        if 0 < zk < LOSSLESS_ZETA and near.any() and rel[near].max() < LOSSLESS_NOISE * max(noise, 1e-6):
            z[k] = 0.0
            count += 1
    return replace(model, zeta=z), count


def _drop_negligible(w: np.ndarray, H: np.ndarray, model: ModalModel, level: float) -> tuple[ModalModel, int]:
    """Remove modes and real poles whose term ``|phi(jw)| ||R||`` stays below ``level * ||H||``."""
    from dataclasses import replace

    from higs_cli.fit.modal import term_responses

    size = np.maximum(np.linalg.norm(H, ord=2, axis=(1, 2)), 1e-300)
    terms = term_responses(model, w)
    K, J = model.freq.size, model.real.size
    mats = list(model.R_modes) + list(model.R_real)
    keep = [bool(np.max(np.abs(f) * np.linalg.norm(R, 2) / size) >= level) for f, R in zip(terms[:K + J], mats)]
    km, kr = np.array(keep[:K], bool), np.array(keep[K:], bool)
    gone = int((~km).sum() + (~kr).sum())
    if not gone or not any(keep):
        return model, 0
    return replace(model, freq=model.freq[km], zeta=model.zeta[km], R_modes=model.R_modes[km],
                   real=model.real[kr], R_real=model.R_real[kr]), gone


def _poles(model: ModalModel, all_terms: bool = False) -> tuple[FitPole, ...]:
    """The model's poles; terms whose residue is exactly zero (clipped away) are not in the model."""
    out = [FitPole(float(w), float(z)) for w, z, R in zip(model.freq, model.zeta, model.R_modes)
           if all_terms or np.any(R != 0)]
    out += [FitPole(float(a), 1.0, "real") for a, R in zip(model.real, model.R_real) if all_terms or np.any(R != 0)]
    if model.rigid is not None and (all_terms or np.any(model.rigid != 0)):
        out.append(FitPole(0.0, 0.0, "rigid_body"))
    return tuple(sorted(out, key=lambda f: f.freq_rad_s))
