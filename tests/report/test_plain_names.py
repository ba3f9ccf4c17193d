"""Issue 24: names reach figures as plain text and CSV cells intact, in every command.

Every plot of every command is drawn with plant, channel and output names that matplotlib would
read as (broken) mathtext; each must end without a traceback or a hang and write its PNGs. The
time series is read back with ``csv.reader``: every row has the header's field count and the header
holds the names as typed (control characters shown as escapes, as in every output of the tool).
"""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest

from tests.report.conftest import BAD_MATH, CASES, INPUTS, OUTPUTS


def _png_pixels(path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg

    return mpimg.imread(path)


@pytest.mark.parametrize("key", sorted(CASES))
def test_every_plot_is_drawn_with_hostile_names(reports, key):
    run = reports[key]
    assert run.returncode in (0, 1), run.stderr
    assert "Traceback" not in run.stderr, run.stderr
    pngs = set(run.case.pngs)
    if key == "freq":  # one Bode plot per channel as well, under a file name made safe from the name
        pngs |= {p.name for p in run.folder.glob("bode_o*.png")}
        assert len(pngs) == 5, sorted(pngs)
    for name in sorted(pngs):
        img = _png_pixels(run.folder / name)  # decodes: a complete PNG
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 300, name
        assert float(np.std(img[..., :3])) > 0.05, f"{name} is blank"


def test_csv_cells_hold_the_names(reports):
    run = reports["simulate"]
    text = (run.folder / "timeseries.csv").read_text(encoding="utf-8")
    rows = list(csv.reader(io.StringIO(text, newline="")))
    head = rows[0]
    shown = [n.replace("\n", "\\n") for n in OUTPUTS]  # one row per line: a newline in a name is shown as \n
    expect = (["t"] + [f"w_{n}" for n in INPUTS] + [f"y_open_{n}" for n in shown] + [f"u_open_{n}" for n in INPUTS]
              + [f"y_closed_{n}" for n in shown] + [f"u_closed_{n}" for n in INPUTS])
    assert head[:len(expect)] == expect
    assert len(text.splitlines()) == len(rows)  # no row spans two lines
    steps = json.loads((run.folder / "metrics.json").read_text())["steps"]
    assert len(rows) == steps + 1
    assert {len(r) for r in rows} == {len(head)}
    data = np.array(rows[1:], float)
    assert np.all(np.isfinite(data)) and np.all(np.diff(data[:, 0]) > 0)


@pytest.mark.parametrize("text", BAD_MATH + [r"a_b^c{d} \x $1 and $2"])
def test_plain_text_shows_the_text_as_typed(text):
    """A figure holding ``text`` in every kind of text: mathtext fails to draw it (the case is real),
    after :func:`plain_text` it draws, and each text is as wide as the same string drawn as plain text."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from higs_cli.report.figures import plain_text

    def figure():
        fig, ax = plt.subplots(layout="constrained")
        ax.plot([1, 2], [1, 2], label=text)
        ax.set_title(text)
        ax.set_xlabel(text)
        ax.annotate(text, (1.5, 1.5))
        ax.legend(title=text)
        fig.suptitle(text)
        return fig, ax

    fig, ax = figure()
    if text in BAD_MATH:
        with pytest.raises(ValueError):
            fig.savefig(io.BytesIO(), format="png")
    plt.close(fig)
    fig, ax = figure()
    plain_text(fig)
    fig.savefig(io.BytesIO(), format="png")
    ref = fig.text(0, 0, text, parse_math=False, fontsize=ax.title.get_fontsize())
    r = fig.canvas.get_renderer()
    assert ax.title.get_window_extent(r).width == pytest.approx(ref.get_window_extent(r).width)
    assert ax.title.get_text() == text and ax.get_legend().get_texts()[0].get_text() == text
    plt.close(fig)
