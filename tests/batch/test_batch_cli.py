"""`higs batch` end to end: exit codes, --json/--junit files, a killed run resumed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from batch_helpers import ROOT, check_junit  # noqa: E402  (on sys.path via conftest)

from higs_cli.batch.core import HOOK_ENV, read_results


def higs(*args: str, env: dict | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "higs_cli", *args], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, cwd=cwd or ROOT, timeout=240)


def test_usage_errors_exit_2(tmp_path, small_lib):
    r = higs("batch", str(tmp_path / "nothing-here"))
    assert r.returncode == 2 and "no such file or folder" in r.stderr and "Traceback" not in r.stderr
    r = higs("batch", str(small_lib), "--steps", "certify,desgin")
    assert r.returncode == 2 and "unknown step 'desgin'" in r.stderr
    r = higs("batch", str(tmp_path / "*.yaml"))
    assert r.returncode == 2 and "matches no plant file" in r.stderr
    r = higs("batch", str(small_lib), "--jobs", "0", "--timeout-per-plant", "5")
    assert r.returncode == 2 and "needs worker processes" in r.stderr
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    r = higs("batch", str(small_lib), "--steps", "load", "--results", str(blocker / "r.jsonl"))
    assert r.returncode == 2 and "--results: cannot write" in r.stderr and "Traceback" not in r.stderr


def test_exit_codes_json_and_junit(tmp_path, lib_with_bad):
    out, junit = tmp_path / "out.json", tmp_path / "report.xml"
    r = higs("batch", str(lib_with_bad / "chain2_collocated.yaml"), str(lib_with_bad / "sign_flipped.yaml"),
             "--steps", "load", "--json", str(out), "--junit", str(junit), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out.jsonl").exists()                            # default results file
    data = json.loads(out.read_text())
    assert [p["name"] for p in data["plants"]] == ["chain2_collocated", "sign_flipped"]
    assert data["plants"][0]["numbers"] == {"load.inputs": 1, "load.outputs": 1, "load.n_states": 4,
                                            "load.has_frd": False}
    check_junit(junit, 2)
    # a bad file anywhere: exit 1, an error row and error testcases for it, the others still run
    r = higs("batch", str(lib_with_bad), "--steps", "load", "--json", str(out), "--junit", str(junit),
             "--jobs", "2", cwd=tmp_path)
    assert r.returncode == 1
    data = json.loads(out.read_text())
    status = {Path(p["plant_file"]).stem: p["status"] for p in data["plants"]}
    assert status == {"beam_pinned_5modes": "pass", "chain2_collocated": "pass", "sign_flipped": "pass",
                      "undamped_oscillator": "pass", "velocity_output": "pass",
                      "zz_bad_syntax": "error", "zz_controller": "error"}
    root = check_junit(junit, 7)
    errs = [c.get("classname") for c in root.iter("testcase") if c.find("error") is not None]
    assert sorted(Path(e).stem for e in errs) == ["zz_bad_syntax", "zz_controller"]


def test_killed_run_resumes_without_redoing_or_losing(tmp_path, small_lib):
    results = tmp_path / "run.jsonl"
    slow = {"sign_flipped": 120, "undamped_oscillator": 120, "velocity_output": 120}
    cmd = [sys.executable, "-m", "higs_cli", "batch", str(small_lib), "--steps", "load", "-q",
           "--results", str(results)]
    proc = subprocess.Popen(cmd, cwd=tmp_path, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env={**os.environ, HOOK_ENV: json.dumps({"sleep": slow})})
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(read_results(results)) < 2:
            time.sleep(0.1)
        time.sleep(0.5)                                                  # now inside a slow plant
        assert proc.poll() is None
    finally:
        os.killpg(proc.pid, signal.SIGKILL)                              # the run and its workers
        proc.wait(10)
    before = read_results(results)
    assert [Path(r["plant_file"]).stem for r in before] == ["beam_pinned_5modes", "chain2_collocated"]
    text_before = results.read_text()
    out = tmp_path / "final.json"
    r = higs("batch", str(small_lib), "--steps", "load", "--resume", "--results", str(results),
             "--json", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    plants = json.loads(out.read_text())["plants"]
    assert len(plants) == 5 and all(p["status"] == "pass" for p in plants)
    resumed = {Path(p["plant_file"]).stem for p in plants if p["resumed"]}
    assert resumed == {"beam_pinned_5modes", "chain2_collocated"}
    assert results.read_text().startswith(text_before)                 # appended, old lines intact
    after = read_results(results)
    assert sorted(Path(x["plant_file"]).stem for x in after) == sorted(Path(p["plant_file"]).stem for p in plants)
