"""``certify(plant)``: the NI / strictly-NI verdict with every number that supports it."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from higs_cli.errors import InputError
from higs_cli.ni.bands import pencil_candidates, scan_bands
from higs_cli.ni.checks import Structure, structural_checks
from higs_cli.ni.result import Certificate, CertifyResult, Check, ViolationBand
from higs_cli.ni.scaling import modal_coordinates
from higs_cli.plant import Plant, StateSpace
from higs_cli.verdicts import NI_VERDICTS, PoleClass, Verdict

NI_DEFINITION = ("frequency-domain NI of the transfer function G(s) = C (sI - A)^-1 B + D, with internal "
                 "stability of the given realization: every pole of A in Re s <= 0, poles on the imaginary axis "
                 "semisimple (at s = 0 at most double) with Hermitian PSD residues (lim s^2 G(s) >= 0 at a double "
                 "origin pole), and j(G(jw) - G(jw)^*) >= 0 for all w > 0. A hidden (uncontrollable or unobservable) "
                 "mode is reported by the minimality check; the NI-lemma certificate needs a minimal realization")


def _mode_signs(ss: StateSpace, poles: np.ndarray, pf=None) -> list[tuple[float, float, float]]:
    """(frequency, sign measure, phase measure) per oscillatory mode.

    Residue R of the pole lambda = s + jw (w > 0): an NI mode has j R Hermitian PSD (for
    k / (s^2 + 2 z w s + w^2), j R = k / (2 w_d) > 0). ``sign`` = lambda_min(herm(jR)) / ||R||
    (near -1 for a wrong-sign mode), ``phase`` = ||skew part of jR|| / ||R|| (near 1 for a mode
    rotated by 90 degrees, e.g. a velocity output). With the partial fractions ``pf`` of
    :mod:`higs_cli.ni.structured` the residues are theirs (herm(jR) = S / 2, skew(jR) = j P / 2, each
    R of rank one, so ||R||_2 = ||R||_F); else from an eigen-decomposition of A.
    """
    if ss.n_states == 0:
        return []
    if pf is not None:
        osc = pf.omega > 0
        nr = np.maximum(pf.nR[osc], 1e-300)
        sgn = np.linalg.eigvalsh(0.5 * pf.S[osc])[:, 0] / nr
        ph = np.abs(np.linalg.eigvalsh(0.5 * pf.P[osc])).max(axis=1, initial=0.0) / nr
        return [(float(abs(lam)), float(a), float(b)) for lam, a, b in zip(pf.lam[osc], sgn, ph)]
    try:
        lam, V = np.linalg.eig(ss.A)
        W = np.linalg.inv(V)
    except np.linalg.LinAlgError:
        return []
    if not np.all(np.isfinite(W)) or np.linalg.cond(V) > 1e10:
        return []
    out = []
    for i, l in enumerate(lam):
        if l.imag <= 0:
            continue
        R = np.outer(ss.C @ V[:, i], W[i] @ ss.B)
        jR = 1j * R
        nr = max(np.linalg.norm(R, 2), 1e-300)
        h = 0.5 * (jR + jR.conj().T)
        k = 0.5 * (jR - jR.conj().T)
        out.append((float(abs(l)), float(np.linalg.eigvalsh(h)[0] / nr), float(np.linalg.norm(k, 2) / nr)))
    return out


def _cause(b: ViolationBand, st: Structure, modes, ss: StateSpace) -> str:
    parts = []
    if b.lo_rad_s == 0.0:  # None: an edge decided by round-off, not DC
        if st.skew_G0 > 0 and any("skew G(0)" in c for c in st.failed_causes):
            parts.append(f"skew G(0) (||G0 - G0^T||/2 = {st.skew_G0:.3g}) makes j(G - G*) indefinite at DC")
        elif st.D_skew > 0 and any("skew D" in c for c in st.failed_causes):
            parts.append("skew D")
        else:
            parts.append("low-frequency term CA^-2B + (CA^-2B)^T not >= 0")
    if b.hi_rad_s is None and not b.edge_limited_by_roundoff:
        if any("skew D" in c for c in st.failed_causes):
            parts.append("skew D: j(D - D^T) is indefinite at high frequency")
        elif st.Q_eig.size and any("indefinite CB" in c for c in st.failed_causes):
            parts.append(f"indefinite CB + B^T C^T (eigenvalues {', '.join(f'{q:.4g}' for q in st.Q_eig)}): "
                         "the 1/w term at high frequency")
        elif any("Markov" in c or "CAB" in c for c in st.failed_causes):
            parts.append("higher Markov terms at infinity (CAB skew or CA^2B) on the null space of CB + B^T C^T")
        else:  # CB, CAB, CA^2B decide nothing (e.g. all exactly 0): the test grid's top decided it
            parts.append("j(G - G*) < 0 up to the top of the test grid (1e3 x the largest pole): a Markov term "
                         "beyond CA^2B (or one within its radius) leads at infinity")
    hi = b.hi_outer if b.hi_outer is not None else np.inf
    near = [m for m in modes if b.lo_outer / 1.5 <= m[0] <= hi * 1.5]
    for w, sgn, ph in near:
        if sgn < -0.5:
            parts.append(f"wrong-sign mode at {w:.6g} rad/s (residue of opposite sign)")
        elif ph > 0.5:
            parts.append(f"phase-rotated mode at {w:.6g} rad/s (velocity-like or non-collocated output)")
    if not parts:
        if near:
            parts.append(f"modal interaction near {near[0][0]:.6g} rad/s (non-collocated zeros)")
        else:
            parts.append("sign change of j(G - G*) between modes (non-collocated zeros)")
    return "; ".join(parts)


def _square_or_fail(plant: Plant) -> None:
    if not plant.is_square:
        p, m = plant.shape
        field = "state_space.B/C" if plant.ss is not None else "frd.file"
        raise InputError(plant.source_file or plant.name, field,
                         f"NI needs a square plant (as many outputs as inputs); got {p} outputs x {m} inputs")


# an explicit certificate is tried first at every size; the NI-lemma SDP is solved (when that fails)
# up to this many states; above it the verdict rests on the frequency test (measured: 100 states
# 60 s, 1.7 GB for the SDP)
SDP_MAX_STATES = 60


def _explicit_certificate(ss: StateSpace, co, det_ok: bool) -> tuple[Certificate | None, str]:
    """Verified explicit certificate of a decoupled modal plant, or (None, why not)."""
    from higs_cli.ni.modal_cert import modal_certificate

    if not det_ok:
        return None, "poles at the origin (the explicit construction is for the Xiong form, det A != 0)"
    cert, why = modal_certificate(ss, co)
    if cert is not None and not cert.verified:
        return None, (f"{why}: max eig(AY + YA^T) = {cert.max_eig_lyap:.3g} (scale {cert.lyap_scale:.3g}), "
                      f"||B + AYC^T||/||B|| = {cert.rel_residual:.3g}, min eig Y = {cert.min_eig_Y:.3g}")
    return cert, why


def one_blas_thread():
    """One BLAS thread: certify runs many small decompositions, which threaded BLAS slows down
    (10-30x measured on a loaded host)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a dependency, but a missing one only costs speed
        import contextlib

        return contextlib.nullcontext()
    # threadpoolctl limits only the libraries already loaded: load scipy's own BLAS/LAPACK first
    # (measured: a 200-state Hessenberg reduction took 3.4 s with threaded BLAS on a loaded host, 0.02 s without)
    import scipy.linalg  # noqa: F401

    return threadpool_limits(limits=1, user_api="blas")


def frequency_candidates(ss: StateSpace, co, structured: bool | None = None, pf=None) -> tuple[np.ndarray, str]:
    """(positive w where lambda_min(j(G - G*)) may change sign, how they were found).

    From the modal partial fractions (:mod:`higs_cli.ni.structured`: O(n m^2) per frequency, no 2n
    eigenvalue problem) when A has a well-conditioned modal basis, else (or with ``structured=False``)
    from the even pencil (:func:`higs_cli.ni.bands.pencil_candidates`, one QZ of size 2n + m). ``pf``:
    the plant's :func:`higs_cli.ni.structured.partial_fractions` (None: it has none).
    """
    if not ss.n_states:
        return np.empty(0), "no"
    if structured is not False:
        from higs_cli.ni.structured import NO_STRUCTURE, covering_candidates

        if pf is None:
            return pencil_candidates(ss, co.T, co.Tinv), f"even-pencil (no modal covering: {NO_STRUCTURE})"
        found, why = covering_candidates(pf)
        if found is not None:
            return found, "modal-covering"
        return pencil_candidates(ss, co.T, co.Tinv), f"even-pencil (no modal covering: {why})"
    return pencil_candidates(ss, co.T, co.Tinv), "even-pencil"


def certify_ss(ss: StateSpace, *, want_lmi: bool = True, structured: bool | None = None) -> dict:
    """The model part of :func:`certify` (no precision, no data): checks, bands, certificate.

    ``structured`` chooses how the frequency test finds its candidates (:func:`frequency_candidates`):
    None (the default) uses the modal structure where there is one, False always the even pencil."""
    from higs_cli.ni.lmi import certify_lmi

    tm: dict[str, float] = {}
    t = time.perf_counter()
    co = modal_coordinates(ss.A, ss.B, ss.C)
    st = structural_checks(ss, co.T, co.Tinv, co.blocks)
    tm["structural"] = time.perf_counter() - t
    t = time.perf_counter()
    from higs_cli.ni.structured import partial_fractions

    pf = partial_fractions(ss, co) if ss.n_states else None
    cands, how = frequency_candidates(ss, co, structured, pf)
    # evaluate G(jw) in the well-conditioned coordinates: the round-off level (and the error of
    # a backward-stable solve) then scales with max|lambda|, not with a badly scaled ||A||
    Am, Bm, Cm = co.transform(ss.A, ss.B, ss.C)
    failed = {c.name for c in st.checks if not c.passed}
    ends = (bool(failed & {"G(0) = G(0)^T", "w -> 0: CA^-2B + (CA^-2B)^T >= 0", "D = D^T"}),
            bool(failed & {"CB + B^T C^T >= 0", "w -> inf: CAB symmetric on null(CB + B^T C^T)", "D = D^T",
                           "w -> inf: -(CA^2B + (CA^2B)^T) >= 0 on null(CB + B^T C^T)"}))
    # a decade above the largest pole H(w) is its Markov expansion (the remainder after three terms is
    # ~1e-3 of the first): each term's radius enters with its power of w
    markov = (10.0 * float(np.max(np.abs(st.poles))), st.markov_radii) if ss.n_states else None
    scan = (scan_bands(StateSpace(Am, Bm, Cm, ss.D), st.poles, cands, alt=ss, ends=ends, markov=markov, witness=True)
            if ss.n_states else None)
    modes = _mode_signs(ss, st.poles, pf)
    bands = []
    if scan is not None:
        for b in scan.bands:
            worst, at = b.worst, b.at_rad_s
            if b.lo_rad_s == 0.0 and st.G0 is not None:  # the DC value itself, exactly
                h0 = np.linalg.eigvalsh(0.5 * (1j * (st.G0 - st.G0.T) + (1j * (st.G0 - st.G0.T)).conj().T))[0]
                if h0 < worst:
                    worst, at = float(h0), 0.0
            bands.append(replace(b, worst=worst, at_rad_s=at, cause=_cause(b, st, modes, ss)))
    tm["frequency"] = time.perf_counter() - t
    checks = list(st.checks)
    ncross = len(scan.crossings) if scan else 0
    checks.append(Check("j(G - G*) >= 0 for all w > 0", not bands,
                        min((b.worst for b in bands), default=None),
                        f"{cands.size} {how} candidate(s), {ncross} confirmed sign change(s) "
                        f"(brentq-refined), {scan.evaluations if scan else 0} evaluations of lambda_min"))
    structural_ok = all(c.passed for c in st.checks if c.name not in ("minimal", "det A != 0"))
    is_ni = bool(st.stable and structural_ok and not bands)
    cert: Certificate | None = None
    t = time.perf_counter()
    lmi_skipped = ""
    if want_lmi and is_ni and st.minimal and ss.n_states:
        # the explicit modal certificate first, at every size (O(n^3), no SDP, checked in the original
        # coordinates by the same rule as an SDP solution); the SDP only when none is verified and
        # n <= SDP_MAX_STATES (it costs ~n^4.5 time, n^3.6 memory)
        cert, why_not = _explicit_certificate(ss, co, st.det_ok)
        if cert is None and ss.n_states <= SDP_MAX_STATES:
            cert = certify_lmi(ss, co, det_ok=st.det_ok)
        if cert is None:
            lmi_skipped = (f"lmi: skipped (n > {SDP_MAX_STATES}): verdict rests on the exact frequency test "
                           "and the residue checks")
            checks.append(Check("NI-lemma LMI", is_ni, None, f"{lmi_skipped} (no explicit certificate: {why_not})"))
    if cert is not None:
        checks.append(Check("NI-lemma LMI" if cert.form == "xiong" else "generalized NI LMI (P >= 0)",
                            cert.verified, cert.rel_residual,
                            f"checked from Y: eig Y in [{cert.min_eig_Y:.3g}, {cert.max_eig_Y:.3g}], "
                            f"max eig(AY + YA^T) = {cert.max_eig_lyap:.3g} (scale {cert.lyap_scale:.3g}), "
                            f"||B + AYC^T||/||B|| = {cert.rel_residual:.3g}; {cert.coordinates} coordinates; "
                            f"solver {cert.solver_status}"))
    elif want_lmi and not lmi_skipped:
        why = ("no states (static gain G = D)" if not ss.n_states else
               "not minimal (the NI lemma needs a minimal realization)" if not st.minimal else "the plant fails the tests above")
        checks.append(Check("NI-lemma LMI", is_ni, None, f"not attempted: {why}"))
    tm["lmi"] = time.perf_counter() - t
    strict = False
    strict_detail = ""
    if is_ni and not ss.n_states:
        strict_detail = "static gain G = D: j(G - G*) = 0 at every frequency"
    if is_ni and scan is not None:
        # strictness is judged where the modes are; the ends (w -> 0, w -> inf) always tend to 0
        nzp = np.abs(st.poles)[np.abs(st.poles) > 0]
        lo_s, hi_s = (0.1 * nzp.min(), 10 * nzp.max()) if nzp.size else (0.0, np.inf)
        inner = (scan.omega_eval >= lo_s) & (scan.omega_eval <= hi_s)
        pos = scan.lam_min_eval[inner] > scan.tol_eval[inner]
        strict = bool(st.hurwitz and np.all(pos) and not scan.touching)
        if not st.hurwitz:
            strict_detail = "poles on the imaginary axis (lossless modes)"
        elif scan.touching:
            strict_detail = f"j(G - G*) singular at w = {', '.join(f'{w:.6g}' for w in scan.touching)} rad/s"
        elif not np.all(pos):
            w_bad = scan.omega_eval[inner][~pos][0]
            strict_detail = f"j(G - G*) singular (lambda_min at round-off level) e.g. at {w_bad:.6g} rad/s"
        checks.append(Check("strictly NI (A Hurwitz, j(G - G*) > 0 on (0, inf))", strict,
                            float(np.min(scan.lam_min_eval[inner])) if np.any(inner) else None,
                            strict_detail or "A Hurwitz and lambda_min > round-off at every test point"))
    undecided = list(st.undecided) + (list(scan.undecided) if scan is not None else [])
    return {"structure": st, "checks": checks, "bands": bands, "scan": scan, "certificate": cert,
            "is_ni": is_ni, "undecided": undecided, "lmi_skipped": lmi_skipped, "strict": strict, "strict_detail": strict_detail, "timings": tm,
            "crossings": tuple(float(c) for c in (scan.crossings if scan else ()))}


def certify(plant: Plant) -> CertifyResult:
    """Decide whether ``plant`` is strictly NI, NI, NI within its stated precision, or not NI.

    Raises
    ------
    InputError
        For a non-square plant ("NI needs a square plant").
    """
    t_all = time.perf_counter()
    _square_or_fail(plant)
    notes: list[str] = list(plant.notes)  # what reading the file did to the model (a descriptor E applied)
    frd_info = None
    frd_bands: tuple[ViolationBand, ...] = ()
    if plant.ss is None:
        from higs_cli.ni.frd import frd_analysis

        frd_info, frd_bands = frd_analysis(plant.frd)
        ok = not frd_bands
        checks = (Check("j(G - G*) >= 0 over the measured band", ok, frd_info["min_lambda"], frd_info["scope"]),)
        verdict = Verdict.NI if ok else Verdict.NOT_NI
        summary = (("NI over the measured band only" if ok else "Not NI: the measured data violate "
                    "j(G - G*) >= 0 inside the measured band")
                   + f" ({frd_info['scope']}); data cannot show stability or behaviour outside it.")
        G0 = plant.frd.response[0].real.copy()
        notes.append("dc_gain is the real part of the response at the lowest measured frequency")
        if not ok:
            notes.append("without a model the data's noise level is unknown, so every measured violation decides; "
                         "with a model in the same file a violation within the data's scatter around it does not")
        return CertifyResult(plant.name, plant.shape, verdict, summary, checks, frd_bands, G0, None,
                             frd=frd_info, notes=tuple(notes),
                             timings_s={"total": time.perf_counter() - t_all}, source_file=plant.source_file,
                             headline=("NI over the measured band only; nothing is claimed outside it." if ok else
                                       "Not NI: the measured data violate NI inside the measured band."))
    ss = plant.ss
    with one_blas_thread():
        core = certify_ss(ss)
    st: Structure = core["structure"]
    checks = list(core["checks"])
    bands = list(core["bands"])
    timings = dict(core["timings"])
    if st.hidden_note:
        notes.append(st.hidden_note)
    if core["lmi_skipped"]:
        notes.append(core["lmi_skipped"])
    if not st.det_ok:
        notes.append("det A = 0 (poles at the origin): the generalized NI test is used; the HIGS stability "
                     "theorem of the paper needs det A != 0, so it does not apply as stated")
    if plant.frd is not None:
        from higs_cli.ni.frd import data_checks, frd_analysis

        t = time.perf_counter()
        # frd_bands holds only the violations beyond the data's scatter around the model (see frd.py)
        frd_info, frd_bands = frd_analysis(plant.frd, ss)
        checks.extend(data_checks(frd_info, frd_bands, core["is_ni"]))
        agree = frd_info["model_agreement"]
        checks.append(Check("model/data agreement", agree["max_rel_error"] <= 0.2, agree["max_rel_error"],
                            f"max relative error {agree['max_rel_error']:.3g} at {agree['at_rad_s']:.6g} rad/s, "
                            f"median {agree['median_rel_error']:.3g} (threshold 0.2 is a guide, not a proof)"))
        timings["frd"] = time.perf_counter() - t
    nearby = nearby_cert = None
    nearby_dist = None
    nearby_detail = ""
    if core["is_ni"] and core["undecided"]:
        verdict = Verdict.UNDECIDED
        summary = ("Undecided: no check fails beyond the round-off level of the data, but the given numbers cannot "
                   "decide NI: " + "; ".join(core["undecided"]) + ".")
    elif core["is_ni"]:
        verdict = Verdict.STRICTLY_NI if core["strict"] else Verdict.NI
        cert = core["certificate"]
        if verdict == Verdict.STRICTLY_NI:
            summary = "Strictly NI: A is Hurwitz and j(G(jw) - G(jw)*) > 0 for every w > 0."
        else:
            summary = f"NI, not strictly NI ({core['strict_detail']})."
        if cert is not None and cert.verified:
            how = "explicit modal construction, no SDP" if "no SDP" in cert.solver_status else "SDP"
            summary += f" NI-lemma certificate verified ({how}; ||B + AYC^T||/||B|| = {cert.rel_residual:.2g})."
        elif not ss.n_states:
            summary += " No states: G = D is symmetric, so NI holds trivially."
        elif core["lmi_skipped"]:
            summary += f" {core['lmi_skipped'][0].upper()}{core['lmi_skipped'][1:]}."
        elif st.minimal:
            summary += " The LMI certificate could not be verified; the verdict rests on the exact frequency test."
        else:
            summary += " Realization not minimal: verdict from the frequency test on G(s) with internal stability of A."
        if st.det_ok:
            summary += " The HIGS stability theorem applies (det A != 0): choose K_h with K_h^-1 - G(0) > 0."
        else:
            summary += " Poles at the origin: the HIGS theorem (det A != 0) does not apply as stated."
        if frd_bands:
            # the data are the device: a model that is NI does not outweigh a measured violation
            verdict = Verdict.NOT_NI
            summary = ("Not NI as measured: the measured data violate j(G - G*) >= 0 inside the measured band "
                       "beyond what their scatter around the model can explain (see the FRD checks), although "
                       f"the model alone is: {summary}")
        elif frd_info is not None and (frd_info.get("scatter") or {}).get("within_scatter"):
            wv = frd_info["scatter"]["worst"]
            summary += (f" The measured data dip below 0 at {frd_info['scatter']['within_points']} point(s) (worst "
                        f"lambda_min {wv['worst']:.3g} at {wv['at_rad_s']:.6g} rad/s), within the radius "
                        f"{wv['radius']:.3g} their scatter around the model can move it: not decisive.")
    else:
        causes = "; ".join(st.failed_causes) or "; ".join(sorted({b.cause for b in bands}))
        verdict = Verdict.NOT_NI
        summary = f"Not NI: {causes}."
        if plant.precision is not None:
            from higs_cli.ni.precision import nearby_candidates

            t = time.perf_counter()
            tried = None  # the check of the last candidate certified again (one check, the deciding one)
            for found in nearby_candidates(ss, plant.precision):
                nearby_detail = found.detail
                if not (found.ss is not None and found.distance is not None and found.distance <= 1.0):
                    continue
                sub = certify_ss(found.ss)
                nearby_cert = sub["certificate"]
                nearby_ok = sub["is_ni"] and not sub["undecided"] and nearby_cert is not None and nearby_cert.verified
                tried = Check("NI plant within the precision box", bool(nearby_ok), found.distance,
                              f"{found.detail}; re-certified from scratch: frequency test "
                              f"{'passed' if sub['is_ni'] else 'FAILED'}, LMI "
                              f"{'verified' if nearby_ok else 'not verified'}"
                              f"{', strictly NI' if sub['strict'] else ''}")
                if nearby_ok:
                    verdict = Verdict.NI_WITHIN_PRECISION
                    nearby, nearby_dist = found.ss, found.distance
                    summary = _within_precision_summary(plant, st, bands, found.distance, found.moved, sub["strict"])
                    break
            if tried is not None:
                checks.append(tried)
            timings["precision_search"] = time.perf_counter() - t
            if verdict == Verdict.NOT_NI:
                from higs_cli.ni.precision import box_excludes_ni

                excluded, why = box_excludes_ni(ss, plant.precision, bands, st.pole_clusters)
                if tried is None:
                    checks.append(Check("NI plant within the precision box", False, found.distance, found.detail))
                if excluded:
                    summary += f" No plant in the precision box can be NI: {why}."
                else:
                    verdict = Verdict.UNDECIDED
                    core["undecided"].append(
                        "the precision box may hold an NI plant: no violation exceeds what the box can move "
                        f"(first order), and the search (D symmetrized; B, C moved; A too when it has a box) found none "
                        f"({found.detail})")
                    summary = ("Undecided: the printed matrices are not NI, but no violation exceeds what the precision "
                               "box can move, and the search for an NI plant inside it (incomplete) found none: "
                               f"{found.detail}.")
        else:
            summary += " (Exact data: no precision given, no tolerance beyond round-off.)"
    timings["total"] = time.perf_counter() - t_all
    headline = {
        Verdict.STRICTLY_NI: "The plant is strictly negative imaginary: the NI/HIGS theory applies.",
        Verdict.NI: "The plant is negative imaginary (not strictly): the NI theory applies.",
        Verdict.NI_WITHIN_PRECISION: "The printed model is not NI, but a plant within the printing precision is NI.",
        Verdict.UNDECIDED: "Undecided: the given numbers cannot decide NI at their own round-off level; nothing is certified.",
        Verdict.NOT_NI: "The plant is not negative imaginary: the NI/HIGS guarantee does not apply.",
    }[verdict]
    if verdict == Verdict.NOT_NI and core["is_ni"] and frd_bands:
        headline = ("The model is NI, but the measured data violate NI inside the measured band: "
                    "the NI/HIGS guarantee does not apply to the measured device.")
    if verdict == Verdict.NI_WITHIN_PRECISION and any("indefinite CB" in c for c in st.failed_causes):
        headline = ("As printed the plant is not NI (CB + B^T C^T is indefinite, so a claim that it is > 0 fails "
                    "for these digits), but a plant within the printing precision is NI: the paper-style claim "
                    "holds only up to precision, and a HIGS design is guaranteed for that nearby NI plant.")
    if not st.det_ok and verdict in NI_VERDICTS:
        headline = headline.replace("the NI/HIGS theory applies", "but det A = 0, so the HIGS theorem does not apply as stated")
    # the clusters a user needs to see: near the origin or the imaginary axis, or not decided
    shown = tuple(c for c in st.pole_clusters if c.classification != PoleClass.DAMPED or abs(c.center.real) <= 10 * c.radius)
    return CertifyResult(plant.name, plant.shape, verdict, summary, tuple(checks), tuple(bands) + frd_bands,
                         st.G0, core["certificate"], core["crossings"], nearby, nearby_cert, nearby_dist,
                         nearby_detail, frd_info, tuple(notes), timings, plant.source_file, headline,
                         shown, tuple(core["undecided"]) if verdict == Verdict.UNDECIDED else (), NI_DEFINITION)


def _within_precision_summary(plant: Plant, st: Structure, bands, dist: float, moved: str, strict: bool) -> str:
    where = ", ".join(f"[{b.edge_text('lo')}, {b.edge_text('hi')}) rad/s"
                      for b in bands)
    worst = min((b.worst for b in bands), default=0.0)
    s = (f"NI within precision: the model as printed is not NI (violation bands {where}; worst {worst:.3g}), "
         f"but moving {moved} by at most {dist:.2f} of the stated precision gives a plant that is "
         f"{'strictly ' if strict else ''}NI (re-certified: frequency test and LMI).")
    if any("indefinite CB" in c for c in st.failed_causes):
        q = st.Q_eig
        s += (f" CB + B^T C^T is indefinite as printed (eigenvalues {q[0]:.4g}, {q[-1]:.4g}), so the claim that it is"
              " > 0 does not hold for the printed numbers; it is a cancellation the printed digits cannot resolve,"
              " and a plant within the printing precision is NI, so the data are consistent with an NI plant.")
    s += (" For a HIGS design the stability guarantee holds for that nearby NI plant (use its G(0) and keep a "
          "margin in K_h^-1 - G(0) > 0), not for the printed matrices themselves.")
    return s
