"""Report of ``higs design``: sweep plot, time responses, and a Markdown + self-contained HTML narrative."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from higs_cli.io.atomic import write_json
from higs_cli.report.figures import save_figure, subplots, suptitle, title
from higs_cli.report.html_page import md_table, md_text, write_report_pages
from higs_cli.verdicts import GuaranteeKind, GuaranteeModel


def _ms(v: float | None, settled: bool | None = True) -> str:
    """A settling time (ms below 1 s, else s); ``not settled`` when the run never settled (its value is the segment length)."""
    if settled is False:
        return "not settled"
    if v is None or not math.isfinite(v):
        return "-"
    return f"{v * 1e3:.4g} ms" if v < 1.0 else f"{v:.4g} s"


GUARANTEE_KIND = {GuaranteeKind.LOOP_CERTIFICATE: "loop certificate", GuaranteeKind.NI_THEOREM: "NI theorem",
                  GuaranteeKind.LOOP_CERTIFICATE_FIXED_OMEGA_H: "loop certificate at the delivered omega_h",
                  GuaranteeKind.DATA_ONLY: "data only", GuaranteeKind.NONE: "none"}
GUARANTEE_MODEL = {GuaranteeModel.AS_GIVEN: "the model as given",
                   GuaranteeModel.NEARBY_NI_PLANT: "a nearby NI plant (within the printed precision)",
                   GuaranteeModel.FITTED_MODEL: "the fitted model", GuaranteeModel.MEASURED_DATA: "the measured data",
                   GuaranteeModel.NONE: "-"}


def sweep_figure(result: Any, names: tuple[str, ...], reference: Any = None):
    """Score vs omega_h per channel: every accepted run, the best score per omega_h, the choice.

    The axes keep to the swept omega_h; a reference line outside that range (the first resonance
    can lie a decade away) is named in the legend with its value instead of squeezing the data.
    """
    sw = result.sweep
    c = sw.omega_h.shape[1]
    fig, axes = subplots(1, c, figsize=(max(6.4, 5.2 * c), 4.0), squeeze=False)
    ok = np.isfinite(sw.scores)
    unit = " [ms]" if sw.metric == "settling" else (" [%]" if sw.metric == "overshoot" else "")
    scale = 1e3 if sw.metric == "settling" else 1.0
    for i, ax in enumerate(axes[0]):
        w = sw.omega_h[:, i]
        sc = ax.scatter(w[ok], sw.scores[ok] * scale, c=sw.fraction[ok], cmap="viridis", s=10, vmin=0, vmax=1,
                        label="accepted runs")
        if np.any(~ok):
            top = np.nanmax(sw.scores) * scale * 1.08 if np.any(ok) else 1.0
            ax.scatter(w[~ok], np.full(np.sum(~ok), top), marker="x", color="0.6", s=12, label="rejected")
        uw = np.unique(np.round(w[ok], 6))
        env = [np.min(sw.scores[ok][np.round(w[ok], 6) == u]) * scale for u in uw]
        ax.plot(uw, env, color="k", lw=0.8, label="best at this omega_h")
        j = sw.chosen
        ax.scatter([sw.omega_h[j, i]], [sw.scores[j] * scale], marker="*", s=160, color="red", zorder=5, label="chosen")
        ax.set_xscale("log")
        lo, hi = float(np.min(w)) / 1.15, float(np.max(w)) * 1.15
        lines = []
        ref = sw.context.get("first_resonance_rad_s")
        if ref:
            lines.append((ref[i], dict(color="tab:orange", ls=":", lw=1), "first resonance"))
        cen = sw.context.get("grid_center_rad_s")
        if cen:
            lines.append((cen[i], dict(color="tab:purple", ls="--", lw=0.8), "k_h x first resonance"))
        if reference is not None and len(reference.omega_h) == c:
            lines.append((reference.omega_h[i], dict(color="tab:red", ls="-.", lw=0.8),
                          f"reference ({reference.name or 'compare'})"))
        for x, style, label in lines:
            inside = lo <= x <= hi
            ax.axvline(x, label=label if inside else f"{label}: {x:.4g} rad/s, off scale", **style)
        ax.set_xlim(lo, hi)
        from matplotlib.ticker import NullFormatter

        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(f"omega_h{i + 1} [rad/s]" + (f" ({names[i]})" if i < len(names) else ""))
        ax.set_ylabel(f"{sw.metric}{unit}")
        ax.grid(True, which="both", alpha=0.3)
    fig.colorbar(sc, ax=axes[0].tolist(), label="gain fraction of the K_h search bound", shrink=0.8)
    handles, labels = axes[0][0].get_legend_handles_labels()  # below the axes: never over the points
    fig.legend(handles, labels, loc="outside lower center", ncols=min(4, len(labels)), fontsize=7)
    worst = f", worst case over {sw.context['family_members']} members" if sw.context.get("family_members") else ""
    suptitle(fig, f"omega_h sweep ({sw.n_runs} runs, {sw.context.get('scenario', {}).get('kind', '')}{worst})")
    return fig


def _envelope(t: np.ndarray, y: np.ndarray, buckets: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """At most ~2 ``buckets`` + a few samples of a long trace: each bucket's minimum and maximum, in time
    order. A plot a few hundred pixels wide looks the same (every peak is kept), and drawing it and
    placing the legend no longer scale with the run length."""
    n = t.size
    k = n // buckets
    if k < 4:
        return t, y
    m = buckets * k
    block = y[:m].reshape(buckets, k)
    base = np.arange(buckets) * k
    idx = np.unique(np.concatenate([base + block.argmin(axis=1), base + block.argmax(axis=1),
                                    np.arange(m, n), [0, n - 1]]))
    return t[idx], y[idx]


def response_figure(comparison: Any, names: tuple[str, ...]):
    """Each output: the whole run and a zoom on the first edge; open loop, design, reference."""
    d = comparison.designed
    p = d.closed_loop.y.shape[1]
    sc = comparison.scenario
    closed = list(d.metrics["closed_loop"])
    if comparison.reference is not None:
        closed += list(comparison.reference.metrics["closed_loop"])
    settle = [m.settling_time_s or 0.0 for m in closed]
    span = min(sc.duration_s, max(2e-3, 2.5 * max(settle)))   # zoom on the closed-loop transients
    edges = [float(e) for e in sc.breakpoints() if e < sc.duration_s]
    windows = [("whole run", 0.0, sc.duration_s)]
    windows += [(label, edges[j], min(sc.duration_s, edges[j] + span))
                for j, label in ((0, "first rising edge"), (1, "first falling edge")) if j < len(edges)]
    fig, axes = subplots(p, len(windows), figsize=(max(6.4, 4.2 * len(windows)), 2.8 * p), squeeze=False)
    runs = [(d.open_loop, "open loop", dict(color="0.55", lw=0.8)),
            (d.closed_loop, "designed", dict(color="tab:blue", lw=1.1))]
    if comparison.reference is not None:
        runs.append((comparison.reference.closed_loop, comparison.reference_name or "reference",
                     dict(color="tab:orange", lw=1.0, ls="--")))
    _output_panels(axes, runs, windows, names, p)
    return fig


def _output_panels(axes: Any, runs: list, windows: list, names: tuple[str, ...], p: int) -> None:
    """Row i of ``axes``: output i of every run in ``runs`` ((trajectory, label, style)) over each time window."""
    for i in range(p):
        for ax, (label_, t0, t1) in zip(axes[i], windows):
            for tr, label, kw in runs:
                m = (tr.t >= t0) & (tr.t <= t1)
                tt, yy = _envelope(tr.t[m], tr.y[m, i])
                ax.plot(tt * 1e3, yy, label=label, **kw)
            ax.set_xlabel("time [ms]")  # one time-axis label style in every plot
            ax.set_ylabel("output [plant units]")  # the name is in the title: a long one fits there
            ax.grid(True, alpha=0.3)
            title(ax, f"{names[i] if i < len(names) else f'y{i + 1}'}: {label_}", fontsize=9)
    axes[0][0].legend(fontsize=8)


def family_figure(result: Any, names: tuple[str, ...]):
    """Robust design: the worst member's response next to the nominal one (delivered controller, one row per
    output: the whole run and the first rising edge), and the worst-output settling of every member simulated."""
    fd = result.family
    nom, worst = result.delivered.run, fd.worst_run.run
    p = nom.closed_loop.y.shape[1]
    sc = result.delivered.scenario
    settle = [m.settling_time_s or 0.0 for m in list(nom.metrics["closed_loop"]) + list(worst.metrics["closed_loop"])]
    edges = [float(e) for e in sc.breakpoints() if e < sc.duration_s]
    t0 = edges[0] if edges else 0.0
    windows = [("whole run", 0.0, sc.duration_s), ("first edge", t0, min(sc.duration_s, t0 + max(2e-3, 1.5 * max(settle))))]
    fig, axes = subplots(p + 1, 2, figsize=(9.6, 2.8 * (p + 1)), squeeze=False)
    runs = [(nom.closed_loop, "nominal plant", dict(color="tab:blue", lw=1.1)),
            (worst.closed_loop, f"worst member ({fd.worst_member.label})", dict(color="tab:red", lw=1.0, ls="--"))]
    _output_panels(axes, runs, windows, names, p)
    ax = axes[p][0]
    vals = [m.worst_settling_s for m in fd.members]
    top = max((v for v in vals if v is not None), default=1.0) * 1.1
    xs = np.arange(len(vals))
    ok = [v is not None for v in vals]
    ax.scatter(xs[ok], [v * 1e3 for v in vals if v is not None], s=14, color="tab:blue", label="member")
    if not all(ok):
        ax.scatter(xs[[not o for o in ok]], [top * 1e3] * (len(vals) - sum(ok)), marker="x", color="k", label="not settled")
    w = fd.worst
    ax.scatter([w], [(vals[w] if vals[w] is not None else top) * 1e3], marker="*", s=160, color="tab:red", zorder=5,
               label="worst")
    ax.set_xlabel("member (0 nominal, then corners, then draws)")
    ax.set_ylabel("worst-output settling [ms]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    title(ax, f"settling over the {len(vals)} members simulated", fontsize=9)
    ax = axes[p][1]
    settled = [v * 1e3 for v in vals if v is not None]
    if settled:
        ax.hist(settled, bins=min(20, max(5, len(settled) // 3)), color="tab:blue", alpha=0.7)
        ax.axvline(vals[0] * 1e3 if vals[0] is not None else top * 1e3, color="k", ls=":", label="nominal plant")
        if fd.worst_settling_s is not None:
            ax.axvline(fd.worst_settling_s * 1e3, color="tab:red", ls="--", label="worst")
        ax.legend(fontsize=8)
    ax.set_xlabel("worst-output settling [ms]")
    ax.set_ylabel("members")
    ax.grid(True, alpha=0.3)
    title(ax, "spread of the settling times" + (f" ({len(vals) - len(settled)} not settled)"
                                                if len(settled) < len(vals) else ""), fontsize=9)
    suptitle(fig, f"robust design for the family of {fd.family}: delivered controller")
    return fig


def plant_yaml(plant: Any, description: str) -> str:
    """A plant file of ``plant``'s state-space model at full precision (``repr`` of every float), and its
    implementation when it has one: ``higs simulate`` loads it."""
    import yaml

    ss = plant.ss
    data: dict[str, Any] = {"name": plant.name, "description": description,
                            "state_space": {k: [[float(v) for v in row] for row in M] for k, M in
                                            (("A", ss.A), ("B", ss.B), ("C", ss.C), ("D", ss.D))}}
    imp = plant.implementation
    block = {k: v for k, v in (("sample_rate_hz", imp.sample_rate_hz), ("delay_samples", imp.delay_samples),
                               ("output_limit", list(imp.output_limit) if imp.output_limit else None)) if v is not None}
    if block:
        data["implementation"] = block
    return "# Written by `higs design --family`: the worst member simulated, in the nominal plant's modal coordinates.\n" + \
        yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=120)


def family_text(result: Any) -> str:
    """The robust design's paragraph: how K_h and omega_h were chosen, the certificate, the spread, the worst member."""
    fd = result.family
    c = fd.certificate
    sp = fd.spread
    tried = ", ".join(f"c = {s:g} {v}" for s, v in fd.bisection)
    margin = "" if c.margin_lower_bound is None else f" (margin lower bound {c.margin_lower_bound:.4g})"
    w = fd.worst_member
    st = fd.settings
    stats = "none settled" if "max_s" not in sp else (f"min {_ms(sp['min_s'])}, median {_ms(sp['median_s'])}, "
                                                     f"max {_ms(sp['max_s'])}")
    what = (f"the nominal plant, {fd.corners} corners of the box and {fd.draws} members drawn log-uniformly with "
            f"seed {fd.seed}" if fd.kind == "modes" else "the nominal plant and the member files")
    return (f"Family of {md_text(fd.family)} ({fd.kind}). **Rigorous:** the family loop certificate of the delivered "
            f"K_h (continuous HIGS loop, every omega_h, every member) is **{c.family_verdict}**{margin}. K_h = "
            f"{fd.gain_scale:g} x the nominal design's K_h ({', '.join(f'{k:.6g}' for k in fd.nominal_k_h)}): c = 1 "
            f"first, then up to {fd.bisection_steps} bisection steps, keeping the largest c proved ({tried}). "
            f"**Sampled:** omega_h minimizes the worst-case settling over {sp['members']} members ({what}) on the "
            f"nominal design's sweep; a point where a member does not settle is rejected. Every member was then "
            f"simulated with the delivered controller (`higs_cli.simulate`, {st['engine']} engine at "
            f"{st['sample_rate_hz']:g} Hz, delay {st['delay_samples']} samples, the design's {st['scenario']['kind']} "
            f"scenario): worst-output settling {stats}"
            + (f", {sp['not_settled']} not settled" if sp["not_settled"] else "")
            + f". Worst member: {md_text(w.label)}" + (f" (scales [a, b, g] per mode {w.params})" if w.params else "")
            + f", settling {_ms(w.worst_settling_s, w.worst_settling_s is not None)}, written as worst_member.yaml "
            "(`higs simulate worst_member.yaml --controller CTRL` repeats it).")


def narrative(plant: Any, result: Any, comparison: Any | None) -> list[tuple[str, str]]:
    """(heading, paragraph) pairs explaining the choice; every figure is the delivered controller's."""
    L = result.lmi
    c = result.controller
    d = result.delivered
    gs = result.guarantees
    lines = []
    for g in gs:
        margin = "" if g["margin"] is None else f", margin {g['margin']:.4g}"
        engine = "" if g["engine"] is None else f", {g['engine']} engine"
        lines.append(f"- **{GUARANTEE_KIND[g['kind']]}** for {GUARANTEE_MODEL[g['model']]}{engine}{margin}: {g['text']}")
    out = [("Guarantees", f"certify verdict **{result.certify_verdict}**; the guarantees that hold, strongest first:\n\n"
            + "\n".join(lines))]
    binding = max(L.requirements, key=lambda r: r.load)
    gains = ", ".join(f"{k:.4g}" for k in c.k_h)
    kh_txt = (f"K_h by the LMI K_h^-1 - sym G(0) >= {L.margin_required:g} I with the DC-gain increase bounded by "
              f"{L.max_dc_gain_increase:g}x, objective {L.objective} (Clarabel status {L.status}, which by itself "
              f"proves nothing). The largest equal gain the bare stability LMI allows is "
              f"1/lambda_max(sym G(0)) = {L.equal_gain_bound:.5g}. The requirement closest to its boundary is "
              f"'{binding.name}' (load {binding.load:.4g}; 1 = on the boundary). The delivered controller uses "
              f"{L.gain_fraction:.3g} of the optimum: k_h = {gains}. "
              f"Independent check of the delivered gains: lambda_min(K^-1 - sym G(0)) = {L.margin:.4g}; DC gain from "
              f"an input disturbance rises by up to {result.dc_gain_increase:.3g}x in gain mode.")
    if L.backoff < 1.0:
        kh_txt += f" The solver's point sat on a boundary and was scaled by {L.backoff:.9f} to lie strictly inside."
    lc = result.loop_check
    if lc is not None and lc.certified_gain_scale is not None:
        kh_txt += (f" Certified synthesis: the plant is not NI, so the loop certificate ({lc.engine} engine) is the "
                   f"guarantee; the K_h search ran inside its certified gain range, and the delivered k_h "
                   f"({L.gain_fraction:.4g} of the LMI optimum) is certified again.")
    out.append(("Gains", kh_txt))
    sw = result.sweep
    if sw is not None:
        ref = sw.context.get("first_resonance_rad_s", [])
        rel = ", ".join(f"{w / r:.3g}" for w, r in zip(c.omega_h, ref)) if ref else ""
        imp = sw.context.get("implementation", {})
        rej = sw.rejected_counts()
        txt = (f"omega_h by a simulated sweep: {sw.n_runs} runs of the sampled loop at "
               f"{imp.get('sample_rate_hz', 0):g} Hz (delay {imp.get('delay_samples', 0)} samples) on the "
               f"{sw.context.get('scenario', {}).get('kind')} scenario, grid ({sw.layout}) log-spaced around "
               f"k_h times each channel's first resonance ({', '.join(f'{r:.5g}' for r in ref)} rad/s; omega_h "
               f"acts through omega_h / (k_h omega)), gain scaling "
               f"{'fixed' if len(sw.gain_fractions) == 1 else 'swept jointly over ' + ', '.join(f'{f:g}' for f in sw.gain_fractions)}, "
               f"then refined around the best point. Rejected: "
               f"{', '.join(f'{n} {r}' for r, n in rej.items()) or 'none'}. The delivered "
               f"omega_h = {', '.join(f'{w:.5g}' for w in c.omega_h)} rad/s ({rel} x resonance).")
        if sw.context.get("family_members"):
            txt += (f" Robust design: every point was simulated for each of the {sw.context['family_members']} members "
                    "and scored by the worst of them (section Family).")
        for r, v in sw.robustness.items():
            worst = v.get("worst_score")
            val = _ms(worst) if (sw.metric == "settling" and worst is not None) else \
                ("-" if worst is None else f"{worst:.4g}")
            txt += (f" Sensitivity: moving {v.get('parameter', 'omega_h')} by +-{float(v.get('radius', r)) * 100:g} % "
                    f"({v['runs']} runs) gives a worst "
                    f"score of {val}" + (f" ({v['rejected']} rejected)" if v["rejected"] else "") + ".")
        out.append(("Integrator frequencies", txt))
    elif result.omega_method == "frd_describing_function":
        out.append(("Integrator frequencies", "FRD-only plant: omega_h chosen in the frequency domain from the "
                    "describing-function closed loop; a quasi-linear argument, not a simulation or a guarantee."))
    else:
        out.append(("Integrator frequencies", "omega_h fixed on the command line."))
    if d is not None and d.kind == "time_domain":
        sc = d.scenario
        stand_in = (" **This rate is a stand-in** (the plant file sets no implementation.sample_rate_hz): the "
                    "controller file marks it design.sample_rate_source: stand-in, and higs codegen refuses it "
                    "without --sample-rate-hz." if d.sample_rate_source == "stand-in" else "")
        txt = (f"One run of the delivered controller (the simulate API, sampled at {d.sample_rate_hz:g} Hz, delay "
               f"{d.delay_samples} samples, on the {sc.kind} scenario at {sc.frequency_hz:g} Hz over "
               f"{sc.duration_s:.4g} s; `higs simulate PLANT --controller FILE` repeats it): worst-output settling "
               f"{_ms(d.worst_settling_s, d.worst_settling_s is not None)} against "
               f"{_ms(d.open_loop_worst_settling_s, d.open_loop_worst_settling_s is not None)} in open loop"
               + (f"; {sw.metric} score {d.score:.4g}" if sw is not None and d.score is not None else "")
               + ". omega_h does not enter the stability conditions, so the sweep changes performance, not the "
               "guarantee." + stand_in)
        out.append(("Delivered controller", txt))
    elif d is not None:
        worst = min((r["reduction_db"] for r in d.outputs), default=float("nan"))
        out.append(("Delivered controller", f"describing-function closed loop of the delivered controller on the "
                    f"data ({d.engine} HIGS; `higs freq PLANT --controller FILE` repeats it): worst peak "
                    f"reduction {worst:.2f} dB."))
    if comparison is not None and (comparison.reference is not None or comparison.reference_error):
        dset = comparison.worst_settling("designed")
        txt = f"Worst-output settling {_ms(dset)} for the delivered controller"
        if comparison.reference is not None:
            rset = comparison.worst_settling("reference")
            if dset is not None and rset is not None and dset < rset:
                verdict = "faster than"
            elif dset is not None and rset is not None and dset == rset:
                verdict = "no slower than"
            else:
                verdict = "SLOWER than"
            txt += (f", {_ms(rset)} for the reference '{comparison.reference_name}' "
                    f"(k_h = {', '.join(f'{k:.4g}' for k in comparison.reference_controller.k_h)}, omega_h = "
                    f"{', '.join(f'{w:.5g}' for w in comparison.reference_controller.omega_h)}): the design settles "
                    f"{verdict} the reference")
        elif comparison.reference_error:
            txt += f"; the reference failed: {comparison.reference_error}"
        out.append(("Comparison", txt + "."))
    sg = getattr(result, "small_gain", ())
    carriers = [n for n in result.notes if n.startswith("band ") and "multiplier" in n]
    if any(g["kind"] in (GuaranteeKind.LOOP_CERTIFICATE, GuaranteeKind.LOOP_CERTIFICATE_FIXED_OMEGA_H)
           for g in result.guarantees):
        # the loop certificate proves the hybrid loop; it replaces the per-band small-gain heuristic
        out.append(("Loop certificate", "the closed loop is certified (docs/loop_certificate.md); which multiplier "
                    "carries each frequency band: " + ("; ".join(carriers) if carriers else
                                                       "see higs certify --controller --engine continuous") + "."))
        sg = ()
    if sg:
        from higs_cli.synthesis.small_gain import NOTE, describe

        ok = all(b.below_one for b in sg)
        lines = [describe(b) for b in sg]
        out.append(("Small-gain check on the violation bands",
                    f"certify found {len(sg)} band(s) where the plant is not NI, so the NI argument says nothing "
                    f"there; the HIGS sector bounds its gain by k_max, and k_max sup sigma_max(G(jw)) over each band "
                    f"is {'below' if ok else 'NOT below'} one ({NOTE}). "
                    + " ".join(f"{t[:1].upper()}{t[1:]}." for t in lines)))
    if getattr(result, "family", None) is not None:
        out.append(("Family (robust design)", family_text(result)))
    if result.warnings:
        out.append(("Warnings", "\n".join(f"- {w}" for w in result.warnings)))
    if result.notes:
        out.append(("Notes", "\n".join(f"- {n}" for n in result.notes)))
    return out


def _table(comparison: Any) -> list[list[str]]:
    from higs_cli.numbers import num

    rows = [["design", "output", "peak", "worst 2 % settling", "overshoot [%]", "IAE", "DC gain x open loop"]]
    for r in comparison.rows():
        dc = r.get("dc_gain_ratio")
        rows.append([md_text(r["design"]), md_text(r["output"]), num(r.get("peak")), _ms(r["settling_time_s"], r.get("settled")),
                     "-" if r["overshoot_pct"] is None else num(r["overshoot_pct"], 3),
                     num(r["iae"]), "-" if dc is None else f"{num(dc, 4)}x"])
    return rows


def write_report(out_dir: str | Path, plant: Any, result: Any, options: Any, comparison: Any | None) -> list[Path]:
    """Write sweep.png, response.png, report.md, report.html and design.json into ``out_dir`` (robust design:
    also family.png and worst_member.yaml).

    report.md / report.html: the same two names every command's --report folder uses.
    """
    out = Path(out_dir)
    names = plant.output_names()
    written: list[Path] = []
    images: list[tuple[str, str]] = []
    if result.sweep is not None and result.sweep.chosen is not None:
        fig = sweep_figure(result, names, comparison.reference_controller if comparison is not None else None)
        written.append(save_figure(fig, out / "sweep.png", dpi=110))
        images.append(("sweep.png", "Score against omega_h per channel"))
    if comparison is not None:
        written.append(save_figure(response_figure(comparison, names), out / "response.png", dpi=110))
        images.append(("response.png", f"{comparison.scenario.kind} response: open loop, design, reference"))
    fd = getattr(result, "family", None)
    if fd is not None and fd.worst_run is not None:
        from higs_cli.io.atomic import write_text

        written.append(save_figure(family_figure(result, names), out / "family.png", dpi=110))
        images.append(("family.png", "Worst member against the nominal plant, and the settling of every member"))
        written.append(write_text(out / "worst_member.yaml", plant_yaml(
            fd.worst_plant, f"worst member ({fd.worst_member.label}) of the family of {fd.family} with the robust "
            f"design's controller: worst-output settling {_ms(fd.worst_settling_s, fd.worst_settling_s is not None)}")))
    paras = narrative(plant, result, comparison)
    c = result.controller
    md = [f"# HIGS design for {md_text(plant.name)}", "", f"**{md_text(result.headline)}**", "",
          f"Controller `{c.type}`: k\\_h = [{', '.join(f'{k:.6g}' for k in c.k_h)}], "
          f"omega\\_h = [{', '.join(f'{w:.6g}' for w in c.omega_h)}] rad/s" + md_text(_rate_text(result)), ""]
    for head, text in paras:
        md += [f"## {head}", "", text, ""]
    table = _table(comparison) if comparison is not None else None
    if table:
        md += ["## Responses", ""] + md_table(table[0], table[1:], "llrrrrr") + [""]
    for fname, cap in images:
        md += [f"![{cap}]({fname})", ""]
    written += write_report_pages(out, "\n".join(md))
    data = result.to_dict()
    if comparison is not None:
        data["comparison"] = comparison.to_dict()
    written.append(write_json(out / "design.json", data))
    return written


def _rate_text(result: Any) -> str:
    """The controller's sample rate, marked when it is a stand-in."""
    d = result.delivered
    if d is None or d.sample_rate_hz is None:
        return ""
    tag = " (STAND-IN: the plant file sets no rate; not the device's)" if d.sample_rate_source == "stand-in" else ""
    return f", sampled at {d.sample_rate_hz:g} Hz{tag}"

