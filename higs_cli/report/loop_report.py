"""Report of the loop certificate (``higs certify --controller``): report.md, report.html (the shared
page frame), PNG plots.

Plots: lambda_min He Z(jw) with the tau share (T - He(TKG)) and the nu share (He(jw N G)) on a
signed-log axis, so the reader sees which multiplier carries each band; for SISO plants the
Popov-like plot (Re G, w Im G) with the certificate's line Re G + q w Im G = 1/k, q = nu / (tau k).
The grids here are for plotting only; the verdict never uses them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from higs_cli.loop.result import LoopCertificate
from higs_cli.plant import Plant
from higs_cli.report.figures import save_figure, subplots, symlog_ticks, title
from higs_cli.report.html_page import md_images, md_table, md_text, write_report_pages

HZ = 1.0 / (2.0 * np.pi)  # frequency axes in Hz, as in every plot of the tool; the tables keep rad/s


def _he(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + np.conj(np.swapaxes(M, -1, -2)))


def _response(plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    from higs_cli.lti import freqresp

    if plant.ss is None:
        return plant.frd.omega_rad_s, plant.frd.response
    mags = np.abs(np.linalg.eigvals(plant.ss.A))
    mags = mags[mags > 0]
    w = np.unique(np.concatenate([np.logspace(np.log10(mags.min()) - 2, np.log10(mags.max()) + 2, 3000), mags]))
    return w, freqresp(plant.ss, w)


def _plots(res: LoopCertificate, plant: Plant, out: Path) -> list[Path]:
    files = []
    w, G = _response(plant)
    k = np.asarray(res.k_h)
    tau, nu = np.asarray(res.tau), np.asarray(res.nu)
    if res.engine == "continuous" and tau.size:
        T, TK, N = np.diag(tau), np.diag(tau * k), np.diag(nu)
        a = np.linalg.eigvalsh(T[None] - _he(TK[None] @ G))[:, 0]
        b = np.linalg.eigvalsh(_he(1j * w[:, None, None] * (N[None] @ G)))[:, 0]
        z = np.linalg.eigvalsh(T[None] - _he(TK[None] @ G) + _he(1j * w[:, None, None] * (N[None] @ G)))[:, 0]
        fig, ax = subplots(figsize=(8, 4.5))
        f = w * HZ
        ax.semilogx(f, z, "k", lw=2, label="lambda_min He Z (must stay > 0)")
        ax.semilogx(f, a, "tab:blue", lw=1, label="tau share: lambda_min(T - He(T K G))")
        ax.semilogx(f, b, "tab:orange", lw=1, label="nu share: lambda_min He(jw N G)")
        ax.axhline(0, color="grey", lw=0.8)
        lin = max(1e-6, 1e-3 * float(np.max(np.abs(z))))
        ax.set_yscale("symlog", linthresh=lin)
        symlog_ticks(ax, lin, float(max(np.abs(z).max(), np.abs(a).max(), np.abs(b).max())))
        ax.set_xlim(f[0], f[-1])
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel(f"smallest eigenvalue\n(symlog, linear below {lin:.0e})")
        title(ax, f"{res.plant}: He Z(jw), Z = T - TKG + sNG ({res.verdict})")
        ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
        files.append(save_figure(fig, out / "he_z.png", dpi=110))
        if G.shape[1] == 1 and tau[0] > 0:
            g = G[:, 0, 0]
            q = nu[0] / (tau[0] * k[0])
            fig, ax = subplots(figsize=(6, 5))
            ax.plot(g.real, w * g.imag, "tab:blue", lw=1.2, label="(Re G, w Im G)")
            x = np.linspace(min(g.real.min(), 0), max(g.real.max(), 1 / k[0]) * 1.1, 50)
            if q > 0:
                ax.plot(x, (1 / k[0] - x) / q, "tab:red", lw=1, label=f"Re G + q w Im G = 1/k, q = {q:.3g} s")
            ax.axvline(1 / k[0], color="grey", ls=":", lw=1, label="1/k (circle criterion)")
            ax.set_xlabel("Re G(jw)")
            ax.set_ylabel("w Im G(jw)  (rad/s)")
            title(ax, f"{res.plant}: Popov-like plot, the curve must stay below the line")
            ax.legend(fontsize=8)
            ax.grid(True, alpha=0.3)
            files.append(save_figure(fig, out / "popov.png", dpi=110))
    return files


CAPTIONS = {"he_z": "Smallest eigenvalue of He Z(jw) and the share of each multiplier",
            "popov": "Popov-like plot with the certificate's line"}


def _markdown(res: LoopCertificate, images: list[Path]) -> str:
    lines = [f"# Loop certificate: {md_text(res.plant)}", "", f"**Verdict: `{res.verdict}`** ({res.engine} engine), "
             f"K_h = {md_text(list(res.k_h))}", "", md_text(res.theorem), ""]
    if res.reason:
        lines += [f"Reason: {md_text(res.reason)}", ""]
    lines += [f"Multipliers: tau = {md_text(list(res.tau))}, nu = {md_text(list(res.nu))}", ""]
    if res.spr_margin is not None:
        lines += [f"SPR margin min lambda\\_min He Z = {res.spr_margin:.6g} at {res.spr_margin_at_rad_s} rad/s", ""]
    if res.certified_gain_scale is not None:
        lines += [f"Certified gain range: c K\\_h for 0 < c <= {res.certified_gain_scale:.6g}", ""]
    if res.plant_check is not None:
        pc = res.plant_check
        lines += [f"Re-check in the plant's coordinates (diagonally scaled, {pc.precision}): decrease LMI max eig "
                  f"{pc.decrease_max_eig:.3g}, positivity LMI min eig {pc.positivity_min_eig:.3g} "
                  f"({'pass' if pc.passed else 'FAIL'})", ""]
    lines += [f"Note: {n}" for n in res.notes] + ([""] if res.notes else [])
    fx = res.fixed_omega_h
    if fx is not None:
        lines += [f"Certificate for omega_h in {list(fx.omega_h_lo)}..{list(fx.omega_h_hi)} rad/s: **`{fx.verdict}`**, "
                  f"certified at the scales {[round(c, 6) for c in fx.scales_certified]} of K_h (checked: "
                  f"{[round(c, 6) for c in fx.scales_checked]}; no claim between them)"
                  + (f"; {fx.reason}" if fx.reason else ""), ""]
    if res.saturation:
        lines += [f"Saturation: {md_text(res.saturation)}", ""]
    rows = []
    for c in res.checks:
        v = "-" if c.value is None else (f"{c.value:.6g}" if isinstance(c.value, float) else md_text(c.value))
        rows.append([md_text(c.name), "pass" if c.passed else "**FAIL**", v, md_text(c.detail)])
    lines += md_table(["check", "result", "value", "detail"], rows, "llrl")
    if res.bands:
        lines += ["", "Which multiplier carries each band of He Z:", ""]
        lines += md_table(["from [rad/s]", "to [rad/s]", "carrier"],
                          ([f"{b.lo_rad_s:.4g}", f"{b.hi_rad_s:.4g}", md_text(b.carrier)] for b in res.bands), "rrl")
    lines += [""]
    lines += md_images(images, CAPTIONS)
    return "\n".join(lines) + "\n"


def write_loop_report(res: LoopCertificate, plant: Plant, out_dir: str | Path) -> list[Path]:
    """Write report.md, report.html (self-contained) and the PNG plots into ``out_dir``."""
    out = Path(out_dir)
    images = _plots(res, plant, out)
    return images + write_report_pages(out, _markdown(res, images))
