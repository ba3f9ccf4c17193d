"""`--scheduler`: a real Dask LocalCluster on loopback gives the same records as the local run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("distributed")  # Dask is an optional extra (higs[dask])

from batch_helpers import strip_volatile  # noqa: E402  (on sys.path via conftest)

from higs_cli.batch.core import HOOK_ENV, BatchOptions, discover, make_tasks, read_results, run_batch  # noqa: E402


@pytest.fixture(scope="module")
def cluster():
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp://", host="127.0.0.1",
                      dashboard_address=None) as c:
        yield c


def test_dask_equals_local(cluster, lib_with_bad, tmp_path):
    files = discover([str(lib_with_bad)])
    steps = ("load", "certify")
    local = run_batch(files, BatchOptions(steps=steps, jobs=2, results_path=str(tmp_path / "l.jsonl")))
    dask = run_batch(files, BatchOptions(steps=steps, scheduler=cluster.scheduler_address,
                                         results_path=str(tmp_path / "d.jsonl")))
    assert dask.executor == "dask" and len(dask.records) == len(files)
    assert [strip_volatile(r) for r in dask.records] == [strip_volatile(r) for r in local.records]
    assert dask.counts["error"] == 2                                     # the two bad files
    assert len(read_results(tmp_path / "d.jsonl")) == len(files)          # streamed as they finished


def test_dask_timeout_is_an_error_row(cluster, small_lib, tmp_path, monkeypatch):
    monkeypatch.setenv(HOOK_ENV, json.dumps({"sleep": {"sign_flipped": 4}}))
    files = discover([str(small_lib)])
    res = run_batch(files, BatchOptions(steps=("load",), scheduler=cluster.scheduler_address, timeout_s=1.0,
                                        results_path=str(tmp_path / "t.jsonl")))
    by = {r["name"] or r["plant_file"]: r for r in res.records}
    bad = [r for r in res.records if r["status"] == "error"]
    assert len(bad) == 1 and bad[0]["plant_file"].endswith("sign_flipped.yaml")
    assert "timed out after 1 s" in bad[0]["error"]
    assert by["chain2_collocated"]["status"] == "pass"


def test_cli_scheduler_option(cluster, small_lib, tmp_path):
    """`higs batch --scheduler tcp://...` from another process talks to the same cluster."""
    import os
    import subprocess
    import sys

    outs = {}
    for label, extra in (("dask", ["--scheduler", cluster.scheduler_address]), ("local", ["--jobs", "2"])):
        out = tmp_path / f"{label}.json"
        r = subprocess.run([sys.executable, "-m", "higs_cli", "batch", str(small_lib), "--steps", "load",
                            "-q", "--json", str(out), *extra], capture_output=True, text=True, cwd=tmp_path,
                           env=dict(os.environ), timeout=120)
        assert r.returncode == 0, r.stderr
        outs[label] = json.loads(out.read_text())
    assert outs["dask"]["executor"] == "dask" and outs["local"]["executor"] == "local x2"
    strip = lambda ps: [{k: v for k, v in p.items() if k not in ("seconds", "host", "steps", "warnings")}
                        for p in ps]  # noqa: E731
    assert strip(outs["dask"]["plants"]) == strip(outs["local"]["plants"])


def test_worker_without_the_files_rebuilds_them_from_the_task(tmp_path):
    """A remote Dask worker does not see the library: the shipped contents give the same record,
    FRD data file included, and messages name the original files."""
    import dataclasses
    import shutil

    from batch_helpers import BAD_YAML, PLANTS

    from higs_cli.batch.worker import run_plant

    lib = tmp_path / "lib"
    (lib / "data").mkdir(parents=True)
    shutil.copy(PLANTS / "frd_beam_measured.yaml", lib)
    shutil.copy(PLANTS / "data" / "frd_beam_measured.csv", lib / "data")
    (lib / "bad.yaml").write_text(BAD_YAML)
    files = discover([str(lib)])
    tasks = make_tasks(files, BatchOptions(steps=("load",), scheduler="tcp://unused"))
    for task in tasks:
        assert task.payload is not None
        here = run_plant(task)
        away = run_plant(dataclasses.replace(task, plant_path=str(tmp_path / "elsewhere" / Path(task.plant_file).name)))
        assert {k: v for k, v in strip_volatile(away).items() if k != "plant_path"} == \
            {k: v for k, v in strip_volatile(here).items() if k != "plant_path"}
    frd = run_plant(dataclasses.replace(tasks[1], plant_path="/nonexistent/frd_beam_measured.yaml"))
    assert frd["status"] == "pass" and frd["numbers"]["load.has_frd"] is True
    bad = run_plant(dataclasses.replace(tasks[0], plant_path="/nonexistent/bad.yaml"))
    assert bad["status"] == "error" and bad["error"].startswith(str(lib / "bad.yaml"))
