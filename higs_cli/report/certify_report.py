"""Report of ``higs certify``: report.md, self-contained report.html, PNG plots.

Plots: the eigenvalues of j(G(jw) - G(jw)^*) on a signed-log axis (symlog, so violations of
1e-6 next to resonances of 1e2 are both visible) and the singular values of G(jw), with the
violation bands shaded. The frequency grid here is for plotting only; the verdict never uses it.
"""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np

from higs_cli.io.atomic import save_figure, write_text
from higs_cli.ni.result import CertifyResult
from higs_cli.plant import Plant
from higs_cli.report.html_page import embedded_images, page


def _grid(plant: Plant, res: CertifyResult) -> np.ndarray:
    ss = plant.ss
    pts = [abs(x) for x in np.linalg.eigvals(ss.A) if abs(x) > 0] + [c for c in res.crossings_rad_s if c > 0]
    pts += [b.lo_outer for b in res.violation_bands if b.lo_outer > 0]
    lo, hi = (min(pts) / 1e3, max(pts) * 1e3) if pts else (1e-2, 1e4)
    w = np.unique(np.concatenate([np.logspace(np.log10(lo), np.log10(hi), 1500), np.asarray(pts, float)]))
    poles = np.linalg.eigvals(ss.A)
    for p in poles[np.abs(poles.real) <= 1e-12 * max(np.abs(poles).max(), 1.0)]:
        w = w[np.abs(w - abs(p.imag)) > 1e-6 * max(abs(p.imag), 1e-300)]  # never on an axis pole
    return w


HZ = 1.0 / (2.0 * np.pi)  # the plots use Hz, as every Bode plot of the tool; the tables keep rad/s


def _symlog_ticks(ax, lin: float, top: float) -> None:
    """Major ticks 0, +-10^k at most ~6 per side, none within one decade of 0 (labels never overlap)."""
    from matplotlib.ticker import FixedLocator, NullLocator

    lo_e = int(np.floor(np.log10(lin))) + 1
    hi_e = int(np.ceil(np.log10(max(top, lin * 10))))
    step = max(1, int(np.ceil((hi_e - lo_e + 1) / 6)))
    exps = list(range(hi_e, lo_e - 1, -step))
    ax.yaxis.set_major_locator(FixedLocator([0.0] + [10.0 ** e for e in exps] + [-(10.0 ** e) for e in exps]))
    ax.yaxis.set_minor_locator(NullLocator())


def _shade(ax, res: CertifyResult, hi_default: float, scale: float = 1.0) -> None:
    for b in res.violation_bands:
        lo = max(b.lo_outer * scale, ax.get_xlim()[0])
        hi = b.hi_outer * scale if b.hi_outer is not None else hi_default
        ax.axvspan(lo, hi, color="tab:red" if b.source == "model" else "tab:orange", alpha=0.15, lw=0)


def _plots(plant: Plant, res: CertifyResult, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from higs_cli.lti import freqresp

    files = []
    if plant.ss is not None:
        w = _grid(plant, res)
        G = freqresp(plant.ss, w)
        src = "model"
    else:
        w, G, src = plant.frd.omega_rad_s, plant.frd.response, "measured data"
    H = 1j * (G - np.conj(np.swapaxes(G, 1, 2)))
    lam = np.linalg.eigvalsh(0.5 * (H + np.conj(np.swapaxes(H, 1, 2))))
    sv = np.linalg.svd(G, compute_uv=False)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    lin = max(np.min(np.abs(lam[np.abs(lam) > 0])) if np.any(np.abs(lam) > 0) else 1e-12, 1e-14 * np.abs(lam).max())
    f = w * HZ
    for k in range(lam.shape[1]):
        ax.plot(f, lam[:, k], lw=1.2, label=f"eigenvalue {k + 1}")
    ax.set_xscale("log")
    ax.set_yscale("symlog", linthresh=lin)
    _symlog_ticks(ax, lin, float(np.abs(lam).max()))
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlim(f[0], f[-1])
    _shade(ax, res, f[-1], HZ)
    for c in res.crossings_rad_s:
        ax.axvline(c * HZ, color="tab:red", lw=0.6, ls=":")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(f"eigenvalues of j(G - G*)\n(symlog, linear below {lin:.0e})")
    ax.set_title(f"{res.plant}: NI test ({src}); shaded = violation bands")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    files.append(save_figure(fig, out / "ni_eigenvalues.png", dpi=110))
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for k in range(sv.shape[1]):
        ax.loglog(w * HZ, sv[:, k], lw=1.2, label=f"sigma {k + 1}")
    ax.set_xlim(w[0] * HZ, w[-1] * HZ)
    _shade(ax, res, w[-1] * HZ, HZ)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("singular values of G(jw) [plant units]")
    ax.set_title(f"{res.plant}: singular values ({src})")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    files.append(save_figure(fig, out / "singular_values.png", dpi=110))
    plt.close(fig)
    return files


def _cell(text: str) -> str:
    """Markdown table cell: pipes (as in ||x||) escaped."""
    return text.replace("|", "\\|")


def _markdown(res: CertifyResult, images: list[Path]) -> str:
    lines = [f"# NI certification: {res.plant}", "", f"**Verdict: `{res.verdict}`** - {res.headline}", "",
             res.summary, "", "## Checks", "", "| check | result | value | detail |", "|---|---|---|---|"]
    for c in res.checks:
        mark = "n/a" if c.detail.startswith("not attempted") else ("pass" if c.passed else "FAIL")
        val = "-" if c.value is None else (f"{c.value:.6g}" if isinstance(c.value, float) else str(c.value))
        lines.append(f"| {_cell(c.name)} | {mark} | {val} | {_cell(c.detail)} |")
    clusters = getattr(res, "pole_clusters", ())
    if clusters:
        lines += ["", "## Pole clusters near the origin or the imaginary axis", "",
                  "| centre | poles | round-off radius | classification | method |", "|---|---|---|---|---|"]
        for c in clusters:
            lines.append(f"| {c.center:.6g} | {len(c.members)} | {c.radius:.3g} | {c.classification} | {_cell(c.method)} |")
    if getattr(res, "undecided", ()):
        lines += ["", "## Not decided by the data", ""] + [f"- {_cell(u)}" for u in res.undecided]
    lines += ["", "## Violation bands of j(G - G*)", ""]
    if res.violation_bands:
        lines += ["| from (rad/s) | to (rad/s) | worst | at (rad/s) | source | probable cause |", "|---|---|---|---|---|---|"]
        for b in res.violation_bands:
            lines.append(f"| {b.edge_text('lo')} | {b.edge_text('hi')} | {b.worst:.4g} | {b.at_rad_s:.6g} | {b.source} | {_cell(b.cause)} |")
    else:
        lines.append("None.")
    if res.dc_gain is not None:
        lines += ["", "## G(0)", "", "```", np.array2string(np.asarray(res.dc_gain), precision=6), "```"]
    if res.certificate is not None:
        c = res.certificate
        lines += ["", "## Certificate", "", f"form {c.form}, verified {c.verified}: eig Y in [{c.min_eig_Y:.3g}, "
                  f"{c.max_eig_Y:.3g}], max eig(AY+YA^T) = {c.max_eig_lyap:.3g}, ||B+AYC^T||/||B|| = {c.rel_residual:.3g}"]
    if res.nearby is not None:
        lines += ["", "## Nearby NI plant", "", res.nearby_detail, "", "```",
                  "B = " + np.array2string(res.nearby.B, precision=6),
                  "C = " + np.array2string(res.nearby.C, precision=6), "```"]
    for n in res.notes:
        lines += ["", f"Note: {n}"]
    lines += ["", "## Plots", ""] + [f"![{p.stem}]({p.name})" for p in images]
    return "\n".join(lines) + "\n"


def _html(md_text: str, res: CertifyResult, images: list[Path]) -> str:
    body = [f"<h1>NI certification: {html.escape(res.plant)}</h1>",
            f"<p><b>Verdict: <code>{res.verdict}</code></b> - {html.escape(res.headline)}</p>",
            f"<p>{html.escape(res.summary)}</p>", "<h2>Checks</h2><table border=1 cellspacing=0 cellpadding=3>",
            "<tr><th>check</th><th>result</th><th>value</th><th>detail</th></tr>"]
    for c in res.checks:
        mark = "n/a" if c.detail.startswith("not attempted") else ("pass" if c.passed else "<b>FAIL</b>")
        val = "-" if c.value is None else (f"{c.value:.6g}" if isinstance(c.value, float) else html.escape(str(c.value)))
        body.append(f"<tr><td>{html.escape(c.name)}</td><td>{mark}</td><td>{val}</td><td>{html.escape(c.detail)}</td></tr>")
    body.append("</table><h2>Violation bands</h2>")
    if res.violation_bands:
        body.append("<table border=1 cellspacing=0 cellpadding=3><tr><th>from rad/s</th><th>to rad/s</th>"
                    "<th>worst</th><th>at rad/s</th><th>source</th><th>probable cause</th></tr>")
        for b in res.violation_bands:
            body.append(f"<tr><td>{b.edge_text('lo')}</td><td>{b.edge_text('hi')}</td><td>{b.worst:.4g}</td><td>{b.at_rad_s:.6g}</td>"
                        f"<td>{b.source}</td><td>{html.escape(b.cause)}</td></tr>")
        body.append("</table>")
    else:
        body.append("<p>None.</p>")
    body += embedded_images(images)  # embedded: the HTML file stands alone
    return page("NI certification", body)


def write_certify_report(res: CertifyResult, plant: Plant, out_dir: str | Path) -> list[Path]:
    """Write report.md, report.html (self-contained) and the PNG plots into ``out_dir``."""
    out = Path(out_dir)
    images = _plots(plant, res, out)
    md = _markdown(res, images)
    return images + [write_text(out / "report.md", md), write_text(out / "report.html", _html(md, res, images))]
