"""Plots and reports for `higs df` and `higs freq` (report.md + report.html in the shared page frame)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from higs_cli.report.figures import save_figure, subplots, suptitle, title
from higs_cli.report.html_page import md_table, md_text, write_report_pages


def _db(x: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return 20 * np.log10(np.abs(x))


def _phase(x: np.ndarray) -> np.ndarray:
    return np.degrees(np.unwrap(np.angle(x)))


# ------------------------------------------------------------------ higs df --plot
def df_figure(result: Any):
    """Magnitude and phase of the HIGS DF against the linear integrator and the Clegg limit."""
    from higs_cli.freq.element import CLEGG_MAGNITUDE, CLEGG_PHASE_DEG, describing_function

    w_req = np.asarray(result.frequency_rad_s, float)
    lo, hi = w_req.min(), w_req.max()
    if hi / lo < 10:
        lo, hi = lo / 10, hi * 10
    w = np.logspace(np.log10(lo), np.log10(hi), 400)
    k, wh = result.k_h, result.omega_h
    D = describing_function(k, wh, w)
    f = w / (2 * np.pi)
    fig, (am, ap) = subplots(2, 1, sharex=True, figsize=(7, 6))
    am.semilogx(f, _db(D), label="HIGS describing function")
    am.semilogx(f, _db(wh / w), "--", label="linear integrator ω_h/(jω)")
    am.semilogx(f, _db(CLEGG_MAGNITUDE * wh / w), ":", label="Clegg limit 1.62 ω_h/ω")
    am.axhline(_db(np.array(k)), color="0.6", lw=0.8, label="gain k_h")
    ap.semilogx(f, np.degrees(np.angle(D)), label="HIGS")
    ap.semilogx(f, np.full_like(f, -90.0), "--", label="integrator (-90 deg)")
    ap.semilogx(f, np.full_like(f, CLEGG_PHASE_DEG), ":", label=f"Clegg limit ({CLEGG_PHASE_DEG:.1f} deg)")
    if wh > 0 and k > 0 and lo < wh / k < hi:  # where the DF turns from gain mode to the Clegg-like regime
        for ax in (am, ap):
            ax.axvline(wh / k / (2 * np.pi), color="0.4", lw=0.7, ls="-.",
                       label="corner ω_h/k_h" if ax is am else None)
    am.plot(w_req / (2 * np.pi), _db(result.first), "o", color="C0", ms=4)
    ap.plot(w_req / (2 * np.pi), np.degrees(np.angle(result.first)), "o", color="C0", ms=4)
    if result.sampled is not None:
        am.plot(w_req / (2 * np.pi), _db(result.sampled), "x", color="C3", label=f"sampled @ {result.sample_rate_hz:g} Hz")
        ap.plot(w_req / (2 * np.pi), np.degrees(np.angle(result.sampled)), "x", color="C3")
    am.set_ylabel("magnitude [dB]")
    ap.set_ylabel("phase [deg]")
    ap.set_xlabel("frequency [Hz]")
    title(am, f"HIGS DF, k_h = {k:g}, omega_h = {wh:g} rad/s ({wh / (2 * np.pi):.4g} Hz)")
    am.legend(fontsize=8)
    ap.legend(fontsize=8)
    for ax in (am, ap):
        ax.grid(True, which="both", alpha=0.3)
    return fig


def write_df_plot(result: Any, path: str | Path) -> Path:
    return save_figure(df_figure(result), path, dpi=120)


# ------------------------------------------------------------------ higs freq
CONTROLLER_NAMES = {"higs": "single-HIGS", "multi_higs": "multi-HIGS", "cascade_higs": "cascade-HIGS"}


def _bode_axes(am, ap) -> None:
    """Labels, legend and grid of one magnitude/phase pair of axes."""
    am.set_ylabel("magnitude [dB]")
    ap.set_ylabel("phase [deg]")
    ap.set_xlabel("frequency [Hz]")
    am.legend(fontsize=8)
    for ax in (am, ap):
        ax.grid(True, which="both", alpha=0.3)


def bode_figure(result: Any, channels: list[int] | None = None):
    """Open vs DF closed loop for the diagonal channels, one column per channel (as in the paper)."""
    names = result.channels
    chans = list(range(len(names))) if channels is None else channels
    fig, axes = subplots(2, len(chans), sharex="col", figsize=(max(6.4, 5.2 * len(chans)), 6), squeeze=False)
    styles = {"model": "-", "frd": "."}
    for col, i in enumerate(chans):
        am, ap = axes[0, col], axes[1, col]
        for r in result.responses:
            f = r.omega_rad_s / (2 * np.pi)
            ls = styles.get(r.source, "-")
            ms = 2 if ls == "." else None
            am.semilogx(f, _db(r.open_loop[:, i, i]), ls, color="C0", ms=ms, label=f"open loop ({r.source})")
            am.semilogx(f, _db(r.closed_loop[:, i, i]), ls, color="C3", ms=ms, label=f"closed loop, DF ({r.source})")
            ap.semilogx(f, _phase(r.open_loop[:, i, i]), ls, color="C0", ms=ms)
            ap.semilogx(f, _phase(r.closed_loop[:, i, i]), ls, color="C3", ms=ms)
        title(am, f"{names[i]} -> {names[i]}")
        _bode_axes(am, ap)
    kind = CONTROLLER_NAMES.get(result.controller.get("type"), "HIGS")
    suptitle(fig, f"{result.plant}: open loop vs {kind} closed loop ({result.df_kind})")
    return fig


def offdiag_figure(result: Any):
    """Magnitude of the off-diagonal (cross-coupling) entries, open vs DF closed loop."""
    p = len(result.channels)
    pairs = [(i, j) for i in range(p) for j in range(p) if i != j]
    fig, axes = subplots(1, len(pairs), figsize=(max(6.4, 5.2 * len(pairs)), 3.6), squeeze=False)
    for col, (i, j) in enumerate(pairs):
        ax = axes[0, col]
        for r in result.responses:
            f = r.omega_rad_s / (2 * np.pi)
            ls = "-" if r.source == "model" else "."
            ax.semilogx(f, _db(r.open_loop[:, i, j]), ls, color="C0", ms=2, label=f"open loop ({r.source})")
            ax.semilogx(f, _db(r.closed_loop[:, i, j]), ls, color="C3", ms=2, label=f"closed loop ({r.source})")
        if not any(np.any(np.abs(r.open_loop[:, i, j]) > 0) or np.any(np.abs(r.closed_loop[:, i, j]) > 0)
                   for r in result.responses):
            ax.text(0.5, 0.5, "zero at every frequency (decoupled)", transform=ax.transAxes, ha="center")
        title(ax, f"{result.channels[j]} -> {result.channels[i]}")
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("magnitude [dB]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    return fig


def eigenloci_figure(result: Any):
    """Eigenvalue loci of G(jw)D(jw): the whole loci, and a zoom on the critical point 1.

    The loci of a resonant plant are large circles; the distance to 1 that the check reports is
    invisible at that scale, so the right panel shows 1 with the clearance circle and the closest point.
    """
    fig, axes = subplots(1, 2, figsize=(11, 5))
    e0 = min((r.eigenloci for r in result.responses), key=lambda e: e.min_distance)
    half = max(4.0 * e0.min_distance, 3.0 * e0.clearance, 0.5)
    for k, ax in enumerate(axes):
        for r in result.responses:
            lam = np.linalg.eigvals(r.open_loop @ r.df)
            for c in range(lam.shape[1]):
                ax.plot(lam[:, c].real, lam[:, c].imag, "-" if r.source == "model" else ".", ms=2,
                        color=f"C{c}", label=f"{r.source}, locus {c + 1}")
            e = r.eigenloci
            ax.plot([e.eigenvalue.real], [e.eigenvalue.imag], "ko", ms=4,
                    label=f"closest to 1: {e.min_distance:.3f} at {e.at_hz:.0f} Hz" if k == 1 else None)
        ax.plot([1], [0], "r+", ms=14, mew=2, label="critical point 1" if k == 0 else None)
        ax.set_xlabel("Re lambda(G D)")
        ax.set_ylabel("Im lambda(G D)")
        ax.grid(True, alpha=0.3)
        ax.set_aspect("equal", adjustable="box" if k == 1 else "datalim")
    ring = np.exp(1j * np.linspace(0, 2 * np.pi, 200))
    axes[1].plot(1 + e0.clearance * ring.real, e0.clearance * ring.imag, "r:", lw=1,
                 label=f"clearance {e0.clearance:g}")
    axes[1].set_xlim(1 - half, 1 + half)
    axes[1].set_ylim(-half, half)
    title(axes[0], "eigenloci of G(jw) D(jw), positive feedback")
    title(axes[1], "zoom on the critical point 1")
    axes[0].legend(fontsize=8, loc="best")
    axes[1].legend(fontsize=8, loc="best")
    return fig


def peak_lines(result: Any) -> list[str]:
    """Markdown table of the resonance peaks and the eigenloci check."""
    rows = [[r.source, md_text(p.channel), f"{p.open_loop_peak_db:.2f} dB at {p.open_loop_peak_hz:.1f} Hz",
             f"{p.closed_loop_peak_db:.2f} dB at {p.closed_loop_peak_hz:.1f} Hz", f"{p.reduction_db:.2f} dB",
             f"{p.open_loop_dc_db:.2f} / {p.closed_loop_dc_db:.2f} dB"] for r in result.responses for p in r.peaks]
    lines = md_table(["source", "channel", "open-loop peak", "closed-loop peak", "reduction",
                      "lowest-frequency gain, open / closed"], rows, "llrrrr")
    lines.append("")
    for r in result.responses:
        e = r.eigenloci
        verdict = "clear" if e.passed else ("encirclement count unverified (grid too coarse), not shown clear"
                                            if not getattr(e, "winding_verified", True) else "NOT clear")
        lines.append(f"- Eigenloci ({r.source}): min \\|1 - lambda\\| = {e.min_distance:.4f} at {e.at_hz:.1f} Hz "
                     f"(lambda = {e.eigenvalue.real:.4f}{e.eigenvalue.imag:+.4f}j): {verdict} of 1 "
                     f"(clearance {e.clearance:g}); det(I - G D) net turns over the grid {e.net_turns:+.3f} "
                     f"(largest step {e.max_phase_step_deg:.1f} deg).")
    return lines


CAPTIONS = {"bode.png": "Open loop vs describing-function closed loop, diagonal channels",
            "bode_offdiag.png": "Cross-coupling entries, open vs closed loop",
            "eigenloci.png": "Eigenvalue loci of G(jw) D(jw) and the critical point 1"}


def write_freq_report(result: Any, out_dir: str | Path) -> dict[str, Path]:
    """Write bode.png (+ per channel, off-diagonal, eigenloci), report.md and report.html to ``out_dir``."""
    out = Path(out_dir)
    figs: dict[str, Any] = {"bode.png": bode_figure(result)}
    from higs_cli.io.names import unique_slugs

    captions = dict(CAPTIONS)
    for i, name in enumerate(unique_slugs(["offdiag", *result.channels], "channel")[1:]):
        if len(result.channels) > 1:  # names from the file become safe, unique file-name parts
            figs[f"bode_{name}.png"] = bode_figure(result, [i])
            captions[f"bode_{name}.png"] = f"Channel {md_text(result.channels[i])}"
    if len(result.channels) > 1:
        figs["bode_offdiag.png"] = offdiag_figure(result)
    figs["eigenloci.png"] = eigenloci_figure(result)
    paths = {name: save_figure(fig, out / name, dpi=110) for name, fig in figs.items()}
    ctrl = result.controller
    md = [f"# Frequency response: {md_text(result.plant)}", "",
          f"Controller: {md_text(ctrl['type'])}, k\\_h = {md_text(ctrl['k_h'])}, omega\\_h = {md_text(ctrl['omega_h'])} "
          f"rad/s; describing function of the {result.df_kind}.", "",
          "Closed loop: positive feedback, y = (I - G(jw) D(jw))^-1 G(jw) d, d at the plant input.", "",
          f"![{captions['bode.png']}](bode.png)", ""] + peak_lines(result) + [""]
    for n in figs:
        if n != "bode.png":
            md += [f"![{captions[n]}]({n})", ""]
    md += [f"Note: {md_text(t)}." + "\n" for t in getattr(result, "omitted", ())] + [f"Note: {md_text(result.note)}."]
    paths.update(zip(("report.md", "report.html"), write_report_pages(out, "\n".join(md))))
    return paths


# ------------------------------------------------------------------ higs freq PLANT (no controller)
def open_loop_peaks(responses, names) -> list[dict[str, Any]]:
    """Per source and diagonal channel: the largest |G_ii| (dB, Hz) and the lowest-frequency gain."""
    rows = []
    for source, w, G in responses:
        f = w / (2 * np.pi)
        for i, n in enumerate(names[:G.shape[1]]):
            m = _db(G[:, i, i])
            j = int(np.nanargmax(m))
            rows.append({"source": source, "channel": n, "peak_db": float(m[j]), "peak_hz": float(f[j]),
                         "low_f_db": float(m[0]), "low_f_hz": float(f[0])})
    return rows


def open_loop_figure(plant_name: str, names, responses):
    """Bode plot of every entry G_ij of the plant (model and/or measured data), frequency in Hz."""
    p = len(names)
    m = responses[0][2].shape[2]
    fig, axes = subplots(2, m, sharex="col", figsize=(max(6.4, 5.2 * m), 6), squeeze=False)
    for j in range(m):
        am, ap = axes[0, j], axes[1, j]
        for source, w, G in responses:
            f = w / (2 * np.pi)
            for i in range(p):
                ls = "-" if source == "model" else "."
                lab = f"{names[i]} <- input {j + 1} ({source})"
                am.semilogx(f, _db(G[:, i, j]), ls, ms=2, label=lab)
                ap.semilogx(f, _phase(G[:, i, j]), ls, ms=2)
        title(am, f"from input {j + 1}")
        _bode_axes(am, ap)
    suptitle(fig, f"{plant_name}: open-loop frequency response G(jw)")
    return fig


def write_open_loop_report(plant_name: str, names, responses, out_dir: str | Path) -> dict[str, Path]:
    """Write bode.png, report.md and report.html for the plant alone (``higs freq PLANT``)."""
    from higs_cli.numbers import fixed

    out = Path(out_dir)
    paths = {"bode.png": save_figure(open_loop_figure(plant_name, names, responses), out / "bode.png", dpi=110)}
    rows = [[r["source"], md_text(r["channel"]), fixed(r["peak_db"], 2), fixed(r["peak_hz"], 1), fixed(r["low_f_db"], 2),
             fixed(r["low_f_hz"], 3)] for r in open_loop_peaks(responses, names)]
    md = [f"# Open-loop frequency response: {md_text(plant_name)}", "", "No controller given: the plant alone.", "",
          "![Open-loop Bode plot of every entry of G](bode.png)", ""]
    md += md_table(["source", "channel", "peak [dB]", "at [Hz]", "lowest-frequency gain [dB]", "at [Hz]"], rows, "llrrrr")
    paths.update(zip(("report.md", "report.html"), write_report_pages(out, "\n".join(md))))
    return paths
