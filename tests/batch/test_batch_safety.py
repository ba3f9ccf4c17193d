"""Issue 10, groups 1/3/6 for batch: locked results file, no parsing in the parent, FIFO rows."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from batch_helpers import ROOT  # noqa: E402  (on sys.path via conftest)

from higs_cli.batch.core import BatchOptions, discover, read_results, run_batch
from higs_cli.batch.results import ResultsBusy, ResultsLog, default_results_path
from higs_cli.errors import InputError


def higs(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "higs_cli", *args], capture_output=True, text=True,
                          cwd=cwd or ROOT, timeout=300)


def test_second_log_on_the_same_file_is_refused_until_the_first_closes(tmp_path):
    path = tmp_path / "r.jsonl"
    first = ResultsLog(path, truncate=True)
    first.append({"plant_path": "/a", "status": "pass"})
    with pytest.raises(ResultsBusy, match="in use by another higs batch"):
        ResultsLog(path, truncate=True)
    assert [r["plant_path"] for r in read_results(path)] == ["/a"]  # the refusal truncated nothing
    first.close()
    ResultsLog(path, truncate=False).close()


def test_concurrent_batches_record_every_plant_once_or_refuse(small_lib, tmp_path):
    results = tmp_path / "r.jsonl"
    cmd = [sys.executable, "-m", "higs_cli", "batch", str(small_lib), "--steps", "load", "--jobs", "0", "-q",
           "--results", str(results)]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
             for _ in range(2)]
    outs = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    finished = [o for o in outs if o[0] in (0, 1)]
    assert finished, outs
    for code, err in outs:
        assert "Traceback" not in err
        if code == 2:
            assert "in use by another higs batch" in err and len(err.strip().splitlines()) == 1
    paths = [r["plant_path"] for r in read_results(results)]
    plants = sorted(str(p.resolve()) for p in small_lib.glob("*.yaml"))
    assert sorted(paths) == plants  # every plant exactly once, no torn lines
    assert len(results.read_text().splitlines()) == len(plants)


def test_results_file_that_is_an_input_is_refused(small_lib):
    plant = sorted(small_lib.glob("*.yaml"))[0]
    before = plant.read_bytes()
    r = higs("batch", str(small_lib), "--steps", "load", "--jobs", "0", "--results", str(plant))
    assert r.returncode == 2 and "also an input" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert plant.read_bytes() == before


def test_fifo_and_device_plants_become_error_rows_without_blocking_the_parent(small_lib, tmp_path):
    fifo = small_lib / "zz_fifo.yaml"
    os.mkfifo(fifo)
    files = discover([str(small_lib), "/dev/zero"])
    assert str(fifo) in files and "/dev/zero" in files
    opts = BatchOptions(steps=("load",), jobs=1, timeout_s=5.0, results_path=str(tmp_path / "r.jsonl"))
    res = run_batch(files, opts)
    rows = {Path(r["plant_file"]).name: r for r in res.records}
    assert rows["zz_fifo.yaml"]["status"] == "error" and "FIFO" in rows["zz_fifo.yaml"]["error"]
    assert rows["zero"]["status"] == "error" and "character device" in rows["zero"]["error"]
    assert sum(r["status"] == "pass" for r in res.records) == len(files) - 2


def test_parent_does_not_parse_plant_files(small_lib, tmp_path, monkeypatch):
    import yaml

    def no_parse(*a, **k):
        raise AssertionError("the batch parent parsed a YAML file")

    monkeypatch.setattr(yaml, "safe_load", no_parse)
    monkeypatch.setattr(yaml, "load", no_parse)
    files = discover([str(small_lib)])
    from higs_cli.batch.core import make_tasks

    tasks = make_tasks(files, BatchOptions(steps=("load",)))
    assert [t.file_hash for t in tasks] == [""] * len(files)  # hashed by the worker


def test_resume_still_skips_done_plants_with_worker_side_hashes(small_lib, tmp_path):
    files = discover([str(small_lib)])
    opts = BatchOptions(steps=("load",), in_process=True, results_path=str(tmp_path / "r.jsonl"))
    run_batch(files, opts)
    again = run_batch(files, BatchOptions(steps=("load",), in_process=True, resume=True,
                                          results_path=str(tmp_path / "r.jsonl")))
    assert again.resumed == len(files)
    first = sorted(files)[0]
    Path(first).write_text(Path(first).read_text() + "\n# edited\n")
    third = run_batch(files, BatchOptions(steps=("load",), in_process=True, resume=True,
                                          results_path=str(tmp_path / "r.jsonl")))
    assert third.resumed == len(files) - 1


def test_default_results_path_is_tied_to_the_run(small_lib):
    files = discover([str(small_lib)])
    a = default_results_path(files, ("certify",))
    assert a == default_results_path(list(reversed(files)), ("certify",))
    assert a != default_results_path(files, ("load",)) and a != default_results_path(files[:1], ("certify",))


def test_edge_options_are_one_line(small_lib, tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    for args, part in ((["--timeout-per-plant", "inf"], "finite"),
                       (["--scheduler", "tcp://::bad"], "expected an address"),
                       (["--json", ""], "folder")):
        r = higs("batch", str(small_lib), "--steps", "load", *args, cwd=work)
        assert r.returncode == 2 and part in r.stderr, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert list(work.iterdir()) == []  # a refused run leaves no results file behind


def test_scheduler_that_refuses_is_one_line_after_the_connect_timeout(small_lib):
    pytest.importorskip("distributed")
    from higs_cli.batch import pool

    with pytest.raises(InputError.__mro__[1]) as info:  # ArgumentError is a HigsError
        pool.connect("tcp://127.0.0.1:1", timeout_s=1.0)
    assert "cannot connect" in str(info.value) and "\n" not in str(info.value)


def test_json_of_the_run_is_readable(small_lib, tmp_path):
    out = tmp_path / "o.json"
    r = higs("batch", str(small_lib), "--steps", "load", "--jobs", "0", "-q", "--json", str(out))
    assert r.returncode in (0, 1), r.stderr
    assert len(json.loads(out.read_text())["plants"]) == len(list(small_lib.glob("*.yaml")))


def test_ctrl_c_in_batch_prints_no_worker_tracebacks(small_lib, tmp_path):
    import signal
    import time

    from higs_cli.batch.core import HOOK_ENV

    stems = [p.stem for p in small_lib.glob("*.yaml")]
    env = {**os.environ, HOOK_ENV: json.dumps({"sleep": {s: 120 for s in stems}})}
    p = subprocess.Popen([sys.executable, "-m", "higs_cli", "batch", str(small_lib), "--steps", "load", "-j", "2",
                          "-q", "--results", str(tmp_path / "r.jsonl")], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=env, start_new_session=True, cwd=tmp_path,
                         # a terminal's Ctrl-C: a shell's background job inherits SIGINT ignored
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(15)  # let the workers start (whenever it lands, no process may print a traceback)
    os.killpg(p.pid, signal.SIGINT)  # Ctrl-C reaches the whole process group, as on a terminal
    _out, err = p.communicate(timeout=120)
    assert p.returncode != 0 and "Traceback" not in err, err


def _frd_lib(tmp_path):
    """A plant with FRD data beside it, one whose FRD 'file' is a FIFO, and a plain model plant."""
    import shutil

    from batch_helpers import PLANTS

    lib = tmp_path / "frdlib"
    (lib / "data").mkdir(parents=True)
    shutil.copy(PLANTS / "frd_beam_measured.yaml", lib)
    shutil.copy(PLANTS / "data" / "frd_beam_measured.csv", lib / "data")
    shutil.copy(PLANTS / "chain2_collocated.yaml", lib)
    os.mkfifo(lib / "data" / "pipe.csv")
    (lib / "fifo_frd.yaml").write_text("name: fifo_frd  # old data: ../../outside.csv, /etc/x.csv\n"
                                       "frd: {file: data/pipe.csv}\n")
    return lib


def _no_yaml_in(monkeypatch, only_main_thread: bool):
    import threading

    import yaml

    real_safe, real_load = yaml.safe_load, yaml.load
    calls: list[str] = []  # recorded too: a caller that swallows the error is still caught

    def guard(real):
        def parse(*a, **k):
            if not only_main_thread or threading.current_thread() is threading.main_thread():
                calls.append(threading.current_thread().name)
                raise AssertionError("the batch parent parsed a YAML file")
            return real(*a, **k)
        return parse

    monkeypatch.setattr(yaml, "safe_load", guard(real_safe))
    monkeypatch.setattr(yaml, "load", guard(real_load))
    return calls


def test_dask_payloads_are_built_without_parsing(tmp_path, monkeypatch):
    """--scheduler: the parent ships bytes only (plant file + the data files its text names);
    which FRD file the plant uses is resolved by the task. A FIFO named as data is never opened."""
    import threading

    from higs_cli.batch.core import make_tasks

    lib = _frd_lib(tmp_path)
    files = discover([str(lib)])
    calls = _no_yaml_in(monkeypatch, only_main_thread=False)
    box = {}
    th = threading.Thread(target=lambda: box.update(t=make_tasks(files, BatchOptions(steps=("load",),
                                                                                     scheduler="tcp://unused"))))
    th.start()
    th.join(120)
    assert not th.is_alive(), "building the payloads blocked (a FIFO was opened)"
    by = {Path(t.plant_file).name: t.payload for t in box["t"]}
    frd = by["frd_beam_measured.yaml"]
    assert set(frd) == {"frd_beam_measured.yaml", "data/frd_beam_measured.csv"}
    assert frd["data/frd_beam_measured.csv"] == (lib / "data" / "frd_beam_measured.csv").read_bytes()
    assert set(by["fifo_frd.yaml"]) == {"fifo_frd.yaml"}   # FIFO, '..' and absolute names left out
    assert set(by["chain2_collocated.yaml"]) == {"chain2_collocated.yaml"}
    assert all(t.file_hash == "" for t in box["t"]) and calls == []


def test_dask_run_resolves_frd_files_in_the_task(tmp_path, monkeypatch):
    """A real in-process Dask LocalCluster: the records equal the local run's, while yaml parsing
    fails in the parent's thread (the tasks run on the workers' threads, inside the timeout)."""
    pytest.importorskip("distributed")
    from batch_helpers import strip_volatile
    from dask.distributed import LocalCluster

    lib = _frd_lib(tmp_path)
    files = discover([str(lib)])
    local = run_batch(files, BatchOptions(steps=("load",), jobs=0, in_process=True,
                                          results_path=str(tmp_path / "l.jsonl")))
    calls = _no_yaml_in(monkeypatch, only_main_thread=True)
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp://", host="127.0.0.1",
                      dashboard_address=None) as cluster:
        dask = run_batch(files, BatchOptions(steps=("load",), scheduler=cluster.scheduler_address, timeout_s=120,
                                             results_path=str(tmp_path / "d.jsonl")))
    assert calls == []
    assert [strip_volatile(r) for r in dask.records] == [strip_volatile(r) for r in local.records]
    by = {Path(r["plant_file"]).name: r for r in dask.records}
    assert by["frd_beam_measured.yaml"]["status"] == "pass" and by["frd_beam_measured.yaml"]["frd_file"]
    assert by["fifo_frd.yaml"]["status"] == "error" and "FIFO" in by["fifo_frd.yaml"]["error"]
