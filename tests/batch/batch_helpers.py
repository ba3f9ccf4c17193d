"""Helpers shared by the batch tests (imported by path: pytest runs with --import-mode=importlib)."""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
from higs_cli.data import plants_dir  # noqa: E402

PLANTS = plants_dir()  # the installed package's bundled library
SMALL = ("chain2_collocated", "undamped_oscillator", "sign_flipped", "velocity_output", "beam_pinned_5modes")

BAD_YAML = "name: broken\nstate_space:\n  A: [[1.0, 2.0]\n"            # unclosed bracket
NOT_A_PLANT = "controller:\n  type: higs\n  k_h: 0.5\n  omega_h: 100\n"  # a controller file


def copy_plants(dest: Path, names=SMALL) -> list[Path]:
    dest.mkdir(parents=True, exist_ok=True)
    return [Path(shutil.copy(PLANTS / f"{n}.yaml", dest / f"{n}.yaml")) for n in names]


def strip_volatile(rec: dict) -> dict:
    """A record without timings, host and bookkeeping (what must agree across executors)."""
    drop = {"seconds", "load_seconds", "host", "python", "finished_at", "resumed", "index", "warnings", "higs_version"}
    out = {k: v for k, v in rec.items() if k not in drop}
    out["steps"] = {n: {k: v for k, v in e.items() if k not in ("seconds", "traceback")}
                    for n, e in (rec.get("steps") or {}).items()}
    return out


def check_junit(path: Path, n_cases: int) -> ET.Element:
    """The JUnit structure CI reporters read: testsuites/testsuite/testcase[failure|error|skipped]."""
    root = ET.parse(path).getroot()
    assert root.tag == "testsuites"
    suites = root.findall("testsuite")
    assert len(suites) == 1
    suite = suites[0]
    cases = suite.findall("testcase")
    assert len(cases) == n_cases
    for el in (root, suite):
        for attr in ("tests", "failures", "errors", "time"):
            assert attr in el.attrib, (el.tag, attr)
        assert int(el.get("tests")) == n_cases
        assert int(el.get("failures")) == sum(c.find("failure") is not None for c in cases)
        assert int(el.get("errors")) == sum(c.find("error") is not None for c in cases)
        float(el.get("time"))
    for c in cases:
        assert c.get("classname") and c.get("name") and float(c.get("time")) >= 0
        outcome = [ch.tag for ch in c if ch.tag in ("failure", "error", "skipped")]
        assert len(outcome) <= 1
        for ch in c:
            assert ch.tag in ("failure", "error", "skipped", "system-out")
            if ch.tag in ("failure", "error"):
                assert ch.get("message") and ch.get("type")
    return root
