"""Rendering of simulation results: time-series files, metrics table, response plot, report.md/html."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np


def timeseries_columns(result: Any, input_names, output_names) -> tuple[list[str], np.ndarray]:
    """(header, data) with open and closed loop side by side (they share one time grid)."""
    cols, data = timeseries_parts(result, input_names, output_names)
    return cols, np.column_stack(data)


def timeseries_parts(result: Any, input_names, output_names) -> tuple[list[str], list[np.ndarray]]:
    """(header, columns): the columns of :func:`timeseries_columns` as separate views (no copy)."""
    ol, cl = result.open_loop, result.closed_loop
    cols = ["t"] + [f"w_{n}" for n in input_names]
    data = [cl.t, *cl.w.T]
    cols += [f"y_open_{n}" for n in output_names] + [f"u_open_{n}" for n in input_names]
    N = cl.t.size
    data += [ol.y[:N, i] for i in range(ol.y.shape[1])] + [ol.u[:N, i] for i in range(ol.u.shape[1])]
    cols += [f"y_closed_{n}" for n in output_names] + [f"u_closed_{n}" for n in input_names]
    data += list(cl.y.T) + list(cl.u.T)
    nh = cl.x_h.shape[1]
    labels = [f"h{i + 1}" for i in range(nh)]
    cols += [f"xh_{h}" for h in labels] + [f"e_{h}" for h in labels]
    data += list(cl.x_h.T) + list(cl.e.T)
    if cl.mode is not None:
        cols += [f"mode_{h}" for h in labels]
        data += [cl.mode[:, i].astype(float) for i in range(nh)]
    return cols, data


def write_timeseries(path: Path, result: Any, input_names, output_names, fmt: str) -> Path:
    """The time series as ``.npz`` or as ``.csv`` written by the csv module (names quoted)."""
    from higs_cli.io.atomic import write_bytes, write_chunks

    cols, data = timeseries_parts(result, input_names, output_names)
    if not all(np.all(np.isfinite(d)) for d in data):  # the engine refuses diverged runs; never write NaN
        raise ValueError("non-finite values in a time series")
    if fmt == "npz":
        buf = io.BytesIO()
        np.savez_compressed(buf, **{c: d for c, d in zip(cols, data)})
        return write_bytes(path.with_suffix(".npz"), buf.getvalue())
    from higs_cli.io.names import csv_line

    def chunks():  # streamed: the text of a long run is never held whole in memory
        import csv

        yield csv_line(cols).encode("utf-8")  # a comma or quote in a name stays in its cell, one line per row
        row = ",".join(["%.10g"] * len(cols))  # 10 digits; a number never needs quoting
        for a in range(0, data[0].size, 50_000):
            buf = io.StringIO()
            block = np.column_stack([d[a:a + 50_000] for d in data]).tolist()
            csv.writer(buf, lineterminator="\n").writerows((row % tuple(r)).split(",") for r in block)
            yield buf.getvalue().encode("utf-8")

    return write_chunks(path.with_suffix(".csv"), chunks())


def zoom_window(result: Any, i: int) -> tuple[float, float, float | None]:
    """(t0, t1, edge) of output ``i``'s zoom panel: the edge with the WORST closed-loop settling.

    The panel's title quotes the worst settling over all edges, so the panel must show that edge
    (it used to show the first falling edge whatever the title said). Window: from just before
    the edge to 1.5x the longer of the open- and closed-loop settling times, at most to the next edge.
    """
    from higs_cli.sim.metrics import segment_starts

    cl = result.closed_loop
    t = cl.t
    mc = result.metrics["closed_loop"][i]
    mo = result.metrics["open_loop"][i]
    edge = mc.worst_edge_s if mc.worst_edge_s is not None else mo.worst_edge_s
    if edge is None or t.size < 2:  # no edges (sine, chirp, file, initial): zoom on the open-loop peak
        if t.size < 2:
            return float(t[0]), float(t[0] + 1.0), None
        ol = result.open_loop
        n = min(ol.y.shape[0], t.size)
        tp = float(t[int(np.argmax(np.abs(ol.y[:n, i])))])
        half = 0.06 * (t[-1] - t[0])
        lo = max(float(t[0]), tp - half)
        return lo, min(float(t[-1]), lo + 2 * half), None
    seg = segment_starts(cl.w, result.scenario)
    starts = t[np.minimum(seg, t.size - 1)]
    later = starts[starts > edge + 0.5 * (t[1] - t[0])]
    t_next = float(later[0]) if later.size else float(t[-1])
    settle = max(mc.settling_time_s or 0.0, mo.settling_time_s or 0.0)
    span = t_next - edge
    t1 = min(t_next, edge + max(1.5 * settle, 0.05 * span))
    return float(edge - 0.05 * (t1 - edge)), float(t1), float(edge)


def settling_text(m: Any, digits: int = 3) -> str:
    """Worst 2 % settling of an output's metrics in ms, or ``not settled`` (never the segment length)."""
    from higs_cli.numbers import num

    if m.settling_time_s is None:
        return "-"
    return "not settled" if m.settled is False else f"{num(m.settling_time_s * 1e3, digits)} ms"


def response_figure(result: Any, output_names):
    """Open vs closed loop per output: the full run, and a zoom on the worst-settling edge."""
    from higs_cli.numbers import num
    from higs_cli.report.figures import subplots, suptitle, title

    ol, cl = result.open_loop, result.closed_loop
    p = cl.y.shape[1]
    fig, axes = subplots(p, 2, figsize=(11, 2.8 * p + 0.9), squeeze=False)
    for i in range(p):
        z0, z1, edge = zoom_window(result, i)
        for j, (lo, hi) in enumerate(((cl.t[0], cl.t[-1]), (z0, z1))):
            ax = axes[i, j]
            ms = (ol.t >= lo) & (ol.t <= hi)
            mc = (cl.t >= lo) & (cl.t <= hi)
            ax.plot(ol.t[ms] * 1e3, ol.y[ms, i], color="0.55", lw=0.9, label="open loop")
            ax.plot(cl.t[mc] * 1e3, cl.y[mc, i], color="C0", lw=1.1, label="closed loop (HIGS)")
            ax.set_xlabel("time [ms]")
            ax.set_ylabel("output [plant units]")  # the name is in the row's title: a long one fits there
            ax.grid(alpha=0.3)
            if j == 1:
                mo = result.metrics["open_loop"][i]
                mcl = result.metrics["closed_loop"][i]
                if edge is not None and mcl.settling_time_s is not None:
                    ax.axvline(edge * 1e3, color="k", lw=0.6, ls=":")
                    dashed = ""
                    if mcl.settled is not False:
                        ax.axvline((edge + mcl.settling_time_s) * 1e3, color="C0", lw=0.8, ls="--")
                        dashed = " (dashed)"
                    title(ax, f"worst edge, t = {num(edge * 1e3, 4)} ms: 2 % settling {settling_text(mcl)} closed"
                          f"{dashed}, {settling_text(mo)} open", fontsize=9)
                else:
                    title(ax, "zoom on the open-loop peak", fontsize=9)
            else:
                title(ax, f"output {output_names[i]}: full run", fontsize=9)
                if i == 0:
                    ax.legend(fontsize=8, loc="best")
    eng = f"{result.engine} engine" + (f", {num(result.sample_rate_hz)} Hz" if result.sample_rate_hz else "")
    suptitle(fig, f"{result.scenario.kind} response, {result.controller.type} ({eng})", fontsize=11)
    return fig


def save_response_png(path: Path, result: Any, output_names) -> Path:
    from higs_cli.report.figures import save_figure

    return save_figure(response_figure(result, output_names), path, dpi=110)


def write_sim_report(folder: Path, result: Any, plant: Any, fmt: str = "csv", **context: Any) -> list[Path]:
    """Write report.md, report.html, response.png and the time series into ``folder``."""
    from higs_cli.numbers import num
    from higs_cli.report.html_page import md_table, md_text, write_report_pages

    folder = Path(folder)
    written = [write_timeseries(folder / "timeseries", result, plant.input_names(), plant.output_names(), fmt),
               save_response_png(folder / "response.png", result, plant.output_names())]
    rows = []
    for ol, cl in zip(result.metrics["open_loop"], result.metrics["closed_loop"]):
        for name, m in (("open", ol), ("closed", cl)):
            rows.append([md_text(m.output) if name == "open" else "", name, num(m.peak),
                         "-" if m.overshoot_pct is None else num(m.overshoot_pct, 3), settling_text(m, 4), num(m.iae)])
    eng = result.engine + (f", {num(result.sample_rate_hz)} Hz" if result.sample_rate_hz else "")
    lines = [f"# higs simulate: {md_text(plant.name)}, {result.controller.type}, {result.scenario.kind} ({eng})", ""]
    for k in ("plant_file", "controller_file", "scenario_origin"):
        if context.get(k):
            lines.append(f"- {k.replace('_', ' ')}: {md_text(context[k])}")
    sc = result.scenario.to_dict()
    lines += ["- scenario: " + ", ".join(f"{k} {num(v) if isinstance(v, float) else md_text(v)}" for k, v in sc.items()),
              ""]
    lines += md_table(["output", "loop", "peak", "overshoot [%]", "worst 2 % settling", "IAE"], rows, "llrrrr")
    if result.dc_gain_change is not None:
        fac = ", ".join(f"{num(v, 3)}x" for v in result.dc_gain_change["factors"])
        lines += ["", f"DC gain w -> y in closed loop (positive feedback, gain mode): {fac} the open-loop value."]
    lines += [""] + [f"Note: {md_text(n)}" + "\n" for n in result.notes]
    lines += ["![Open and closed loop, per output: the whole run and the worst-settling edge](response.png)", "",
              "Right panels: the edge with the worst closed-loop settling (dotted: the edge; dashed: settled).", ""]
    return written + write_report_pages(folder, "\n".join(lines))
