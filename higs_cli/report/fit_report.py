"""Report of ``higs fit``: report.md, report.html (the shared page frame), a Bode overlay and a misfit plot.

The overlay shows every channel of the data, the NI model and the unconstrained vector fit (same
poles, free residues) on the data's frequencies, with the bands where the data are not NI shaded.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from higs_cli.report.figures import save_figure, subplots, title
from higs_cli.report.html_page import md_images, md_table, md_text, write_report_pages

HZ = 1.0 / (2.0 * np.pi)  # frequency axes in Hz, as in every plot of the tool; the tables keep rad/s too


def bode_figure(res: Any):
    """Magnitude and phase of each channel: data (dots), NI model (line), unconstrained fit (dashed)."""
    frd = res.plant.frd
    Gd, Gm, Gu = frd.response, res.model_response, res.unconstrained_response
    f = frd.omega_rad_s * HZ
    p, m = Gd.shape[1:]
    fig, axes = subplots(2, p * m, figsize=(max(6.4, 4.2 * p * m), 6), squeeze=False, sharex=True)
    for c in range(p * m):
        i, j = divmod(c, m)
        am, ap = axes[0, c], axes[1, c]
        am.loglog(f, np.abs(Gd[:, i, j]), ".", ms=2, color="0.4", label="data")
        am.loglog(f, np.abs(Gm[:, i, j]), "-", color="tab:blue", lw=1.2, label="NI model")
        ph = np.unwrap(np.angle(Gd[:, i, j]))
        ap.semilogx(f, np.degrees(ph), ".", ms=2, color="0.4")
        # the model's phase as an offset from the data's, so both share one branch of the unwrapping
        ap.semilogx(f, np.degrees(ph + np.angle(Gm[:, i, j] / Gd[:, i, j])), "-", color="tab:blue", lw=1.2)
        if Gu is not None and np.isfinite(Gu[:, i, j]).any():
            am.loglog(f, np.abs(Gu[:, i, j]), "--", color="tab:orange", lw=0.9, label="unconstrained fit")
        for b in res.data_not_ni_bands:
            for ax in (am, ap):
                ax.axvspan(b["lo_rad_s"] * HZ, b["hi_rad_s"] * HZ, color="tab:red", alpha=0.12, lw=0)
        title(am, f"G{i + 1}{j + 1}" + (" (red: data not NI)" if res.data_not_ni_bands and c == 0 else ""))
        ap.set_xlabel("frequency [Hz]")
    axes[0, 0].set_ylabel("|G| [plant units]")
    axes[1, 0].set_ylabel("phase [deg]")
    axes[0, 0].legend(fontsize=8)
    return fig


def misfit_figure(res: Any):
    """Relative misfit per point of the NI model and of the unconstrained fit."""
    from higs_cli.fit.diagnostics import point_misfit

    frd = res.plant.frd
    f = frd.omega_rad_s * HZ
    fig, ax = subplots(figsize=(7, 3.4))
    ax.loglog(f, point_misfit(res.model_response, frd.response), color="tab:blue", lw=1, label="NI model")
    if res.unconstrained_response is not None:
        e = point_misfit(res.unconstrained_response, frd.response)
        ax.loglog(f, e, color="tab:orange", lw=0.8, label="unconstrained fit")
    for b in res.data_not_ni_bands:
        ax.axvspan(b["lo_rad_s"] * HZ, b["hi_rad_s"] * HZ, color="tab:red", alpha=0.12, lw=0)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("||G_model - G_data|| / ||G_data||")
    title(ax, "relative misfit per frequency point")
    ax.legend(fontsize=8)
    return fig


CAPTIONS = {"bode": "Data, NI model and unconstrained fit per channel", "misfit": "Relative misfit per point"}


def markdown(res: Any, images: list[str]) -> str:
    """The report text: model, poles, certify run, misfit per channel and band, not-NI bands."""
    cert = res.certify
    m = res.misfit
    out = [f"# NI fit of {md_text(res.plant.frd.source or 'the data')}", "",
           f"**certify (fitted model): {cert.verdict}** - {md_text(cert.headline or cert.summary)}", "",
           f"Method `{res.method}`, order {res.order} ({res.plant.ss.n_states} states). {md_text(res.order_rule)}.", ""]
    if res.model_file:
        out += [f"Model file: {md_text(res.model_file)} (the frd block is kept: `higs certify` on it also reports "
                "model/data agreement).", ""]
    out += md_table(["pole", "kind", "freq [rad/s]", "freq [Hz]", "zeta"],
                    ([i, p.kind, f"{p.freq_rad_s:.6g}", f"{p.freq_rad_s / (2 * np.pi):.6g}", f"{p.zeta:.4g}"]
                     for i, p in enumerate(res.poles, 1)), "rlrrr")
    out += ["", f"Misfit ({md_text(m['definition'])}): median {m['median_rel']:.3g}, max {m['max_rel']:.3g}.", ""]
    out += md_table(["channel", "median", "max"],
                    ([md_text(ch), f"{v['median_rel']:.3g}", f"{v['max_rel']:.3g}"] for ch, v in m["per_channel"].items()))
    out += [""] + md_table(["band [rad/s]", "points", "median", "max"],
                           ([f"{b['lo_rad_s']:.4g} - {b['hi_rad_s']:.4g}", b["points"], f"{b['median_rel']:.3g}",
                             f"{b['max_rel']:.3g}"] for b in m["per_band"]))
    out += ["", "## Where the data are not NI", ""]
    if not res.data_not_ni_bands:
        out += ["Nowhere in the fitted band, within the noise level the unconstrained fit estimates.", ""]
    else:
        out += ["The NI model cannot follow the data here; its misfit against the unconstrained fit's is what NI "
                "costs (delay, non-collocated sensing or spillover are the usual causes).", ""]
        out += md_table(["from [rad/s]", "to [rad/s]", "worst lambda\\_min", "at [rad/s]", "NI misfit",
                         "unconstrained misfit"],
                        ([f"{b['lo_rad_s']:.6g}", f"{b['hi_rad_s']:.6g}", f"{b['worst']:.3g}", f"{b['at_rad_s']:.6g}",
                          f"{b['misfit_ni_median']:.3g}", f"{b['misfit_unconstrained_median']:.3g}"]
                         for b in res.data_not_ni_bands), "rrrrrr")
        out.append("")
    out += [f"- {md_text(n)}" for n in res.notes]
    out += [""]
    out += md_images(images, CAPTIONS)
    return "\n".join(out) + "\n"


def write_fit_report(res: Any, out_dir: str | Path) -> list[Path]:
    """Write report.md, report.html (images embedded), bode.png and misfit.png into ``out_dir``."""
    out = Path(out_dir)
    written = [save_figure(make(res), out / name, dpi=110)
               for name, make in (("bode.png", bode_figure), ("misfit.png", misfit_figure))]
    return written + write_report_pages(out, markdown(res, [p.name for p in written]))
