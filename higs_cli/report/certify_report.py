"""Report of ``higs certify``: report.md, report.html (the shared page frame), PNG plots.

Plots: the eigenvalues of j(G(jw) - G(jw)^*) on a signed-log axis (symlog, so violations of
1e-6 next to resonances of 1e2 are both visible) and the singular values of G(jw), with the
violation bands shaded. The frequency grid here is for plotting only; the verdict never uses it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from higs_cli.ni.result import CertifyResult
from higs_cli.plant import Plant
from higs_cli.report.figures import save_figure, subplots, symlog_ticks, title
from higs_cli.report.html_page import md_images, md_matrix, md_table, md_text, write_report_pages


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


def _shade(ax, res: CertifyResult, hi_default: float, scale: float = 1.0) -> None:
    for b in res.violation_bands:
        lo = max(b.lo_outer * scale, ax.get_xlim()[0])
        hi = b.hi_outer * scale if b.hi_outer is not None else hi_default
        ax.axvspan(lo, hi, color="tab:red" if b.source == "model" else "tab:orange", alpha=0.15, lw=0)


def _plots(plant: Plant, res: CertifyResult, out: Path) -> list[Path]:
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
    fig, ax = subplots(figsize=(8, 4.5))
    lin = max(np.min(np.abs(lam[np.abs(lam) > 0])) if np.any(np.abs(lam) > 0) else 1e-12, 1e-14 * np.abs(lam).max())
    f = w * HZ
    for k in range(lam.shape[1]):
        ax.plot(f, lam[:, k], lw=1.2, label=f"eigenvalue {k + 1}")
    ax.set_xscale("log")
    ax.set_yscale("symlog", linthresh=lin)
    symlog_ticks(ax, lin, float(np.abs(lam).max()))
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlim(f[0], f[-1])
    _shade(ax, res, f[-1], HZ)
    for c in res.crossings_rad_s:
        ax.axvline(c * HZ, color="tab:red", lw=0.6, ls=":")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(f"eigenvalues of j(G - G*)\n(symlog, linear below {lin:.0e})")
    title(ax, f"{res.plant}: NI test ({src}); shaded = violation bands")
    ax.legend(loc="best", fontsize=8)
    files.append(save_figure(fig, out / "ni_eigenvalues.png", dpi=110))
    fig, ax = subplots(figsize=(8, 4.5))
    for k in range(sv.shape[1]):
        ax.loglog(w * HZ, sv[:, k], lw=1.2, label=f"sigma {k + 1}")
    ax.set_xlim(w[0] * HZ, w[-1] * HZ)
    _shade(ax, res, w[-1] * HZ, HZ)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("singular values of G(jw) [plant units]")
    title(ax, f"{res.plant}: singular values ({src})")
    ax.legend(loc="best", fontsize=8)
    files.append(save_figure(fig, out / "singular_values.png", dpi=110))
    return files


CAPTIONS = {"ni_eigenvalues": "Eigenvalues of j(G - G*) against frequency (must stay >= 0)",
            "singular_values": "Singular values of G(jw)"}


def _markdown(res: CertifyResult, images: list[Path]) -> str:
    lines = [f"# NI certification: {md_text(res.plant)}", "", f"**Verdict: `{res.verdict}`** - {md_text(res.headline)}",
             "", md_text(res.summary), "", "## Checks", ""]
    rows = []
    for c in res.checks:
        mark = "n/a" if c.detail.startswith("not attempted") else ("pass" if c.passed else "**FAIL**")
        val = "-" if c.value is None else (f"{c.value:.6g}" if isinstance(c.value, float) else md_text(c.value))
        rows.append([md_text(c.name), mark, val, md_text(c.detail)])
    lines += md_table(["check", "result", "value", "detail"], rows, "llrl")
    clusters = getattr(res, "pole_clusters", ())
    if clusters:
        lines += ["", "## Pole clusters near the origin or the imaginary axis", ""]
        lines += md_table(["centre", "poles", "round-off radius", "classification", "method"],
                          ([f"{c.center:.6g}", len(c.members), f"{c.radius:.3g}", md_text(c.classification),
                            md_text(c.method)] for c in clusters), "rrrll")
    if getattr(res, "undecided", ()):
        lines += ["", "## Not decided by the data", ""] + [f"- {md_text(u)}" for u in res.undecided]
    lines += ["", "## Violation bands of j(G - G*)", ""]
    if res.violation_bands:
        lines += md_table(["from [rad/s]", "to [rad/s]", "worst", "at [rad/s]", "source", "probable cause"],
                          ([b.edge_text("lo"), b.edge_text("hi"), f"{b.worst:.4g}", f"{b.at_rad_s:.6g}", b.source,
                            md_text(b.cause)] for b in res.violation_bands), "rrrrll")
    else:
        lines.append("None.")
    if res.dc_gain is not None:
        lines += ["", "## G(0)", ""] + md_matrix("G(0)", np.real_if_close(np.asarray(res.dc_gain)))
    if res.certificate is not None:
        c = res.certificate
        lines += ["", "## Certificate", "", md_text(f"form {c.form}, verified {c.verified}: eig Y in [{c.min_eig_Y:.3g}, "
                                                    f"{c.max_eig_Y:.3g}], max eig(AY+YA^T) = {c.max_eig_lyap:.3g}, "
                                                    f"||B+AYC^T||/||B|| = {c.rel_residual:.3g}")]
    if res.nearby is not None:
        lines += ["", "## Nearby NI plant", "", md_text(res.nearby_detail), "", "B of the nearby plant:", ""]
        lines += md_matrix("B", res.nearby.B) + ["", "C of the nearby plant:", ""] + md_matrix("C", res.nearby.C)
    for n in res.notes:
        lines += ["", f"Note: {md_text(n)}"]
    lines += ["", "## Plots", ""]
    lines += md_images(images, CAPTIONS)
    return "\n".join(lines) + "\n"


def write_certify_report(res: CertifyResult, plant: Plant, out_dir: str | Path) -> list[Path]:
    """Write report.md, report.html (self-contained) and the PNG plots into ``out_dir``."""
    out = Path(out_dir)
    images = _plots(plant, res, out)
    return images + write_report_pages(out, _markdown(res, images))
