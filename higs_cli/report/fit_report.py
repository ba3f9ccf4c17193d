"""Report of ``higs fit``: fit.md, self-contained fit.html, a Bode overlay and a misfit plot.

The overlay shows every channel of the data, the NI model and the unconstrained vector fit (same
poles, free residues) on the data's frequencies, with the bands where the data are not NI shaded.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path
from typing import Any

import numpy as np

from higs_cli.io.atomic import save_figure, write_text


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def bode_figure(res: Any):
    """Magnitude and phase of each channel: data (dots), NI model (line), unconstrained fit (dashed)."""
    plt = _plt()
    frd = res.plant.frd
    w, Gd, Gm, Gu = frd.omega_rad_s, frd.response, res.model_response, res.unconstrained_response
    p, m = Gd.shape[1:]
    fig, axes = plt.subplots(2, p * m, figsize=(4.2 * p * m, 6), squeeze=False, sharex=True)
    for c in range(p * m):
        i, j = divmod(c, m)
        am, ap = axes[0, c], axes[1, c]
        am.loglog(w, np.abs(Gd[:, i, j]), ".", ms=2, color="0.4", label="data")
        am.loglog(w, np.abs(Gm[:, i, j]), "-", color="tab:blue", lw=1.2, label="NI model")
        ph = np.unwrap(np.angle(Gd[:, i, j]))
        ap.semilogx(w, np.degrees(ph), ".", ms=2, color="0.4")
        # the model's phase as an offset from the data's, so both share one branch of the unwrapping
        ap.semilogx(w, np.degrees(ph + np.angle(Gm[:, i, j] / Gd[:, i, j])), "-", color="tab:blue", lw=1.2)
        if Gu is not None and np.isfinite(Gu[:, i, j]).any():
            am.loglog(w, np.abs(Gu[:, i, j]), "--", color="tab:orange", lw=0.9, label="unconstrained fit")
        for b in res.data_not_ni_bands:
            for ax in (am, ap):
                ax.axvspan(b["lo_rad_s"], b["hi_rad_s"], color="tab:red", alpha=0.12, lw=0)
        am.set_title(f"G{i + 1}{j + 1}")
        ap.set_xlabel("frequency [rad/s]")
    axes[0, 0].set_ylabel("|G|")
    axes[1, 0].set_ylabel("phase [deg]")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def misfit_figure(res: Any):
    """Relative misfit per point of the NI model and of the unconstrained fit."""
    from higs_cli.fit.diagnostics import point_misfit

    plt = _plt()
    frd = res.plant.frd
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.loglog(frd.omega_rad_s, point_misfit(res.model_response, frd.response), color="tab:blue", lw=1, label="NI model")
    if res.unconstrained_response is not None:
        e = point_misfit(res.unconstrained_response, frd.response)
        ax.loglog(frd.omega_rad_s, e, color="tab:orange", lw=0.8, label="unconstrained fit")
    for b in res.data_not_ni_bands:
        ax.axvspan(b["lo_rad_s"], b["hi_rad_s"], color="tab:red", alpha=0.12, lw=0)
    ax.set_xlabel("frequency [rad/s]")
    ax.set_ylabel("||G_model - G_data|| / ||G_data||")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def markdown(res: Any, images: list[str]) -> str:
    """The report text: model, poles, certify run, misfit per channel and band, not-NI bands."""
    cert = res.certify
    m = res.misfit
    out = [f"# NI fit of {res.plant.frd.source or 'the data'}", "",
           f"**certify (fitted model): {cert.verdict}** - {cert.headline or cert.summary}", "",
           f"Method `{res.method}`, order {res.order} ({res.plant.ss.n_states} states). {res.order_rule}.", ""]
    if res.model_file:
        out += [f"Model file: `{res.model_file}` (the frd block is kept: `higs certify` on it also reports "
                "model/data agreement).", ""]
    out += ["| pole | kind | freq [rad/s] | freq [Hz] | zeta |", "|---|---|---|---|---|"]
    out += [f"| {i} | {p.kind} | {p.freq_rad_s:.6g} | {p.freq_rad_s / (2 * np.pi):.6g} | {p.zeta:.4g} |"
            for i, p in enumerate(res.poles, 1)]
    out += ["", f"Misfit ({m['definition']}): median {m['median_rel']:.3g}, max {m['max_rel']:.3g}.", "",
            "| channel | median | max |", "|---|---|---|"]
    out += [f"| {ch} | {v['median_rel']:.3g} | {v['max_rel']:.3g} |" for ch, v in m["per_channel"].items()]
    out += ["", "| band [rad/s] | points | median | max |", "|---|---|---|---|"]
    out += [f"| {b['lo_rad_s']:.4g} - {b['hi_rad_s']:.4g} | {b['points']} | {b['median_rel']:.3g} | {b['max_rel']:.3g} |"
            for b in m["per_band"]]
    out += ["", "## Where the data are not NI", ""]
    if not res.data_not_ni_bands:
        out += ["Nowhere in the fitted band, within the noise level the unconstrained fit estimates.", ""]
    else:
        out += ["The NI model cannot follow the data here; its misfit against the unconstrained fit's is what NI "
                "costs (delay, non-collocated sensing or spillover are the usual causes).", "",
                "| from [rad/s] | to [rad/s] | worst lambda_min | at [rad/s] | NI misfit | unconstrained misfit |",
                "|---|---|---|---|---|---|"]
        out += [f"| {b['lo_rad_s']:.6g} | {b['hi_rad_s']:.6g} | {b['worst']:.3g} | {b['at_rad_s']:.6g} | "
                f"{b['misfit_ni_median']:.3g} | {b['misfit_unconstrained_median']:.3g} |" for b in res.data_not_ni_bands]
        out.append("")
    out += [f"- {n}" for n in res.notes]
    out += [""] + [f"![{Path(i).stem}]({i})" for i in images]
    return "\n".join(out) + "\n"


def write_fit_report(res: Any, out_dir: str | Path) -> list[Path]:
    """Write fit.md, fit.html (images embedded), bode.png and misfit.png into ``out_dir``."""
    out = Path(out_dir)
    plt = _plt()
    written = []
    for name, make in (("bode.png", bode_figure), ("misfit.png", misfit_figure)):
        fig = make(res)
        written.append(save_figure(fig, out / name, dpi=110))
        plt.close(fig)
    md = markdown(res, [p.name for p in written])
    written.append(write_text(out / "fit.md", md))
    body = []
    for line in md.splitlines():
        if line.startswith("!["):
            name = line[line.index("(") + 1:-1]
            data = base64.b64encode((out / name).read_bytes()).decode()
            body.append(f'<img alt="{html.escape(name)}" src="data:image/png;base64,{data}"/>')
        else:
            body.append(f"<pre>{html.escape(line)}</pre>" if line.startswith("|") else f"<p>{html.escape(line)}</p>")
    page = "<!doctype html><meta charset='utf-8'><title>higs fit</title>\n" + "\n".join(body) + "\n"
    written.append(write_text(out / "fit.html", page))
    return written
