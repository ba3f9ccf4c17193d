"""Issue 10, group 4: the input-signal CSV is converted while it streams (memory near the result's
8 bytes per value, not a list of strings per row), and reads exactly what numpy reads."""

from __future__ import annotations

import tracemalloc

import numpy as np

from higs_cli.io.scenario_files import read_input_csv

N = 30000  # more than three of the reader's 8192-row chunks


def _write(path, with_blank_lines: bool = True):
    t = (np.arange(N) * 1e-4).tolist()
    w = np.random.default_rng(7).standard_normal((N, 2)).tolist()
    with open(path, "w") as fh:
        fh.write("t,w1,w2\n")
        for i in range(N):
            fh.write(f"{t[i]!r},{w[i][0]!r},{w[i][1]!r}\n" + ("\n" if with_blank_lines and i % 997 == 3 else ""))


def test_streamed_reader_equals_numpy_loadtxt(tmp_path):
    p = tmp_path / "w.csv"
    _write(p)
    t, w = read_input_csv(p, 2)
    ref = np.loadtxt(p, delimiter=",", skiprows=1)  # an independent parser (skips blank lines too)
    assert t.shape == (N,) and w.shape == (N, 2)
    np.testing.assert_array_equal(t, ref[:, 0])
    np.testing.assert_array_equal(w, ref[:, 1:])


def test_streamed_reader_keeps_no_row_strings(tmp_path):
    p = tmp_path / "w.csv"
    _write(p, with_blank_lines=False)
    tracemalloc.start()
    try:
        t, w = read_input_csv(p, 2)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    result = t.nbytes + w.nbytes  # 720 kB; the rows kept as strings would take about 10x that
    assert peak < 2 * result + 2_000_000, (peak, result)  # result + one concatenation + the row buffer
