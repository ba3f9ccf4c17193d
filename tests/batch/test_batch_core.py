"""Batch machinery with stand-in steps: discovery, hashing, records, JSON lines, resume, pool."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import pytest
from batch_helpers import PLANTS, SMALL, strip_volatile  # noqa: E402  (on sys.path via conftest)
from hypothesis import given, settings
from hypothesis import strategies as st

from higs_cli.batch.core import (
    HOOK_ENV,
    BatchOptions,
    NoPlants,
    ResultsLog,
    discover,
    file_hash,
    read_results,
    reusable,
    run_batch,
)
from higs_cli.batch.steps import StepSkipped, parse_steps
from higs_cli.batch.worker import Task, run_plant
from higs_cli.errors import NegativeResult


# ---------------------------------------------------------------- stand-in steps
def oracle_certify(plant, ctx):
    """Stand-in certify: returns the file's expected verdict and G(0) from a linear solve."""
    g0 = -plant.ss.C @ np.linalg.solve(plant.ss.A, plant.ss.B) + plant.ss.D
    v = plant.expect.get("verdict", "ni")
    ctx["certify_verdict"] = v
    return {"verdict": v, "g0_trace": float(np.trace(g0)), "passed": v == plant.expect.get("verdict", v)}


def always_not_ni(plant, ctx):
    v = "not_ni"
    exp = plant.expect.get("verdict")
    return {"verdict": v, "passed": v == exp if exp else False}


def design_if_ni(plant, ctx):
    if ctx.get("certify_verdict") == "not_ni":
        raise StepSkipped("plant is not NI")
    if plant.name == "beam_pinned_5modes":
        raise NegativeResult("no feasible gain")
    if plant.name == "undamped_oscillator":
        raise ZeroDivisionError("boom")
    return {"k_h": [0.5]}


STANDIN = {"certify": oracle_certify, "design": design_if_ni}


def _task(path: Path, steps=("certify",), funcs=STANDIN, hook=None) -> Task:
    return Task(0, str(path), str(path.resolve()), file_hash(path), tuple(steps), hook or {}, funcs)


# ---------------------------------------------------------------- discovery
def test_discover_files_folders_globs(tmp_path, small_lib):
    sub = small_lib / "sub"
    sub.mkdir()
    (sub / "deep.yaml").write_text("name: x\n")
    (small_lib / "notes.txt").write_text("not yaml")
    flat = discover([str(small_lib)])
    assert [Path(f).stem for f in flat] == sorted(SMALL)               # non-recursive, *.yaml only
    deep = discover([str(small_lib)], recursive=True)
    assert len(deep) == len(SMALL) + 1 and any(f.endswith("deep.yaml") for f in deep)
    globbed = discover([str(small_lib / "chain*.yaml"), str(small_lib / "chain2_collocated.yaml")])
    assert [Path(f).name for f in globbed] == ["chain2_collocated.yaml"]   # duplicates dropped
    txt = discover([str(small_lib / "notes.txt")])                        # explicit file: taken as is
    assert txt == [str(small_lib / "notes.txt")]
    for bad in (str(tmp_path / "missing.yaml"), str(tmp_path / "*.nothing"), str(sub / "..." )):
        with pytest.raises(NoPlants):
            discover([bad])
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(NoPlants):
        discover([str(empty)])


def test_file_hash_covers_frd_data(tmp_path):
    import shutil

    lib = tmp_path / "frdlib"
    (lib / "data").mkdir(parents=True)
    shutil.copy(PLANTS / "frd_beam_measured.yaml", lib)
    shutil.copy(PLANTS / "data" / "frd_beam_measured.csv", lib / "data")
    f = lib / "frd_beam_measured.yaml"
    want = hashlib.sha256(f.read_bytes() + b"\0frd\0" + (lib / "data" / "frd_beam_measured.csv").read_bytes())
    h1 = file_hash(f)
    assert h1 == want.hexdigest()
    with open(lib / "data" / "frd_beam_measured.csv", "a") as fh:
        fh.write("401.0,0.0,0.0\n")
    assert file_hash(f) != h1                                            # data changed -> redo


def test_parse_steps():
    assert parse_steps("simulate, certify") == ("certify", "simulate")   # canonical order
    for bad in ("", "certfy", "certify,,nope"):
        with pytest.raises(ValueError):
            parse_steps(bad)


# ---------------------------------------------------------------- one plant
def test_run_plant_outcomes(small_lib, lib_with_bad):
    steps = ("certify", "design")
    recs = {p.stem: run_plant(_task(p, steps)) for p in sorted(small_lib.glob("*.yaml"))}
    ok = recs["chain2_collocated"]
    assert ok["status"] == "pass" and ok["verdict"] == "strictly_ni" and ok["error"] is None
    # chain2: G(0) = 1/k1 (mass 1 is tied to ground by k1 = 1000 N/m; mass 2 hangs on it)
    assert ok["numbers"]["certify.g0_trace"] == pytest.approx(1e-3, rel=1e-12)
    assert ok["steps"]["design"]["numbers"] == {"k_h": [0.5]}
    assert recs["sign_flipped"]["steps"]["design"]["status"] == "skipped"
    assert recs["sign_flipped"]["status"] == "pass"                     # not_ni was expected
    assert recs["beam_pinned_5modes"]["status"] == "fail"               # NegativeResult
    assert recs["beam_pinned_5modes"]["steps"]["design"]["message"] == "no feasible gain"
    err = recs["undamped_oscillator"]
    assert err["status"] == "error" and "ZeroDivisionError: boom" in err["error"]
    assert "Traceback" in err["steps"]["design"]["traceback"]
    bad = recs["zz_bad_syntax"]
    assert bad["status"] == "error" and "invalid YAML syntax" in bad["error"] and bad["steps"] == {}
    ctrl = recs["zz_controller"]
    assert ctrl["status"] == "error" and "controller" in ctrl["error"]   # not a plant file
    json.dumps(recs, allow_nan=False)                                    # every record is JSON


def test_expectation_mismatch_fails(small_lib):
    rec = run_plant(_task(small_lib / "chain2_collocated.yaml", funcs={"certify": always_not_ni}))
    assert rec["status"] == "fail"
    assert rec["steps"]["certify"]["message"] == "verdict not_ni, expected strictly_ni"
    rec2 = run_plant(_task(small_lib / "sign_flipped.yaml", funcs={"certify": always_not_ni}))
    assert rec2["status"] == "pass"


# ---------------------------------------------------------------- JSON lines and resume rules
def test_results_log_survives_torn_line(tmp_path):
    path = tmp_path / "r.jsonl"
    log = ResultsLog(path, truncate=True)
    log.append({"plant_path": "/a", "status": "pass", "hash": "1", "steps_requested": ["certify"]})
    log.close()
    with open(path, "a") as fh:
        fh.write('{"plant_path": "/b", "sta')                            # killed mid-write
    log = ResultsLog(path, truncate=False)
    log.append({"plant_path": "/c", "status": "fail", "hash": "3", "steps_requested": ["certify"]})
    log.close()
    recs = read_results(path)
    assert [r["plant_path"] for r in recs] == ["/a", "/c"]
    done = reusable(recs + [{"plant_path": "/d", "status": "error", "hash": "4",
                             "steps_requested": ["certify"]}], ["certify"])
    assert set(done) == {("/a", "1"), ("/c", "3")}                      # error rows are retried
    assert reusable(recs, ["certify", "design"]) == {}                  # other steps: redo


def test_inprocess_run_and_resume(lib_with_bad, tmp_path):
    files = discover([str(lib_with_bad)])
    res_path = tmp_path / "res.jsonl"
    opts = BatchOptions(steps=("certify",), results_path=str(res_path), in_process=True, step_funcs=STANDIN)
    first = run_batch(files, opts)
    assert [r["plant_file"] for r in first.records] == files
    assert first.counts == {"pass": 5, "fail": 0, "error": 2} and not first.ok
    lines = read_results(res_path)
    assert [strip_volatile(r) for r in lines] == [strip_volatile(r) for r in first.records]
    # change one plant file: only it and the two error rows are redone
    f = lib_with_bad / "chain2_collocated.yaml"
    f.write_text(f.read_text() + "\n# edited\n")
    seen = []
    again = run_batch(files, BatchOptions(**{**opts.__dict__, "resume": True}), progress=seen.append)
    redone = sorted(Path(r["plant_file"]).stem for r in again.records if not r["resumed"])
    assert redone == ["chain2_collocated", "zz_bad_syntax", "zz_controller"]
    assert again.resumed == 4 and len(seen) == len(files)
    assert len(read_results(res_path)) == len(files) + 3                 # appended, nothing lost


# ---------------------------------------------------------------- local worker processes
def test_local_pool_matches_inprocess_and_survives_timeout_and_crash(lib_with_bad, tmp_path, monkeypatch):
    files = discover([str(lib_with_bad)])
    base = dict(steps=("load",), timeout_s=None)
    ref = run_batch(files, BatchOptions(**base, in_process=True, results_path=str(tmp_path / "a.jsonl")))
    par = run_batch(files, BatchOptions(**base, jobs=2, results_path=str(tmp_path / "b.jsonl")))
    assert [strip_volatile(r) for r in par.records] == [strip_volatile(r) for r in ref.records]
    assert {r["host"] for r in par.records} and par.counts == {"pass": 5, "fail": 0, "error": 2}
    # a hung plant and a plant that kills its worker: error rows, the others go on
    monkeypatch.setenv(HOOK_ENV, json.dumps({"sleep": {"beam_pinned_5modes": 60}, "exit": ["sign_flipped"]}))
    hurt = run_batch(files, BatchOptions(steps=("load",), jobs=2, timeout_s=3.0,
                                         results_path=str(tmp_path / "c.jsonl")))
    by = {Path(r["plant_file"]).stem: r for r in hurt.records}
    assert len(by) == len(files)
    assert by["beam_pinned_5modes"]["status"] == "error"
    assert "timed out after 3 s" in by["beam_pinned_5modes"]["error"]
    assert by["beam_pinned_5modes"]["seconds"] >= 3.0
    assert by["sign_flipped"]["status"] == "error" and "exit code 3" in by["sign_flipped"]["error"]
    for stem in ("chain2_collocated", "undamped_oscillator", "velocity_output"):
        assert strip_volatile(by[stem]) == strip_volatile(next(r for r in ref.records
                                                               if Path(r["plant_file"]).stem == stem))
    assert len(read_results(tmp_path / "c.jsonl")) == len(files)
    os.environ.pop(HOOK_ENV, None)


# ---------------------------------------------------------------- JUnit
def test_junit_classifies_outcomes(lib_with_bad, tmp_path):
    import xml.etree.ElementTree as ET

    from batch_helpers import check_junit

    from higs_cli.report.junit import junit_xml

    files = discover([str(lib_with_bad)])
    res = run_batch(files, BatchOptions(steps=("certify", "design"), in_process=True, step_funcs=STANDIN,
                                        results_path=str(tmp_path / "j.jsonl")))
    path = tmp_path / "j.xml"
    path.write_text(junit_xml(res))
    root = check_junit(path, 2 * len(files))                              # one case per plant and step
    outcome = {}
    for c in root.iter("testcase"):
        tag = next((ch.tag for ch in c if ch.tag != "system-out"), "ok")
        outcome[(Path(c.get("classname")).stem, c.get("name").rsplit(".", 1)[1])] = tag
    assert outcome[("chain2_collocated", "certify")] == "ok"
    assert outcome[("sign_flipped", "design")] == "skipped"
    assert outcome[("beam_pinned_5modes", "design")] == "failure"
    assert outcome[("undamped_oscillator", "design")] == "error"
    assert outcome[("zz_bad_syntax", "certify")] == outcome[("zz_bad_syntax", "design")] == "error"
    suite = root.find("testsuite")
    assert suite.get("skipped") == "2" and suite.get("failures") == "1" and suite.get("errors") == "5"
    assert ET.tostring(root, encoding="unicode").count("<testcase") == 14


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["ok", "failed", "error", "skipped"]), st.text(max_size=40)),
                min_size=1, max_size=12))
def test_junit_counts_and_any_message_text(outcomes):
    """Counts in the XML equal the outcomes fed in; any message text (control characters,
    surrogates, markup) still gives a parseable document."""
    import xml.etree.ElementTree as ET

    from higs_cli.batch.core import BatchResult
    from higs_cli.report.junit import junit_xml

    recs = [{"plant_file": f"p{i}.yaml", "name": f"<p{i}&>", "status": "pass",
             "steps": {"certify": {"status": s, "message": m, "numbers": {"x": i}, "seconds": 0.5}}}
            for i, (s, m) in enumerate(outcomes)]
    xml = junit_xml(BatchResult(records=tuple(recs), steps=("certify",), seconds=1.0, resumed=0,
                                executor="test"))
    root = ET.fromstring(xml.encode("utf-8"))
    suite = root.find("testsuite")
    want = {tag: sum(s == st_ for s, _ in outcomes) for tag, st_ in
            (("failures", "failed"), ("errors", "error"), ("skipped", "skipped"))}
    assert {k: int(suite.get(k)) for k in want} == want
    assert int(suite.get("tests")) == len(outcomes)
    assert float(suite.get("time")) == pytest.approx(0.5 * len(outcomes), abs=1e-3 * len(outcomes))
    names = [c.get("name") for c in suite.iter("testcase")]
    assert names == [f"<p{i}&>.certify" for i in range(len(outcomes))]
