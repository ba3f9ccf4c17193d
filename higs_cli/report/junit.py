"""JUnit XML for `higs batch`: one testcase per plant and step, read by common CI systems.

Layout (the de-facto schema of Jenkins/GitLab/GitHub reporters)::

    <testsuites name tests failures errors skipped time>
      <testsuite name tests failures errors skipped time timestamp hostname>
        <testcase classname="<plant file>" name="<plant name>.<step>" time>
          <failure message type>...</failure> | <error message type>...</error> | <skipped message/>
          <system-out>key numbers as JSON</system-out>
        </testcase>

A verdict that differs from the plant's ``expect`` block (or a step's failed check) is a
``failure``; a bad file, an exception, a timeout or a dead worker is an ``error`` (a plant that
could not be loaded gets one error testcase per requested step).
"""

from __future__ import annotations

import json
import re
import socket
import time
import xml.etree.ElementTree as ET
from typing import Any

_STATUS_TAG = {"failed": "failure", "error": "error", "skipped": "skipped"}
# characters XML 1.0 cannot carry at all (even escaped): control characters, surrogates, U+FFFE/F
_NOT_XML = re.compile(r"[^\u0009\u000a\u000d\u0020-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


def _x(text: Any) -> str:
    """Text safe for an XML attribute or element (invalid characters become U+FFFD)."""
    return _NOT_XML.sub("\ufffd", str(text))


def _cases(rec: dict[str, Any], steps: tuple[str, ...]) -> list[dict[str, Any]]:
    cls = str(rec.get("plant_file"))
    name = rec.get("name") or cls
    out = []
    for step in steps:
        entry = (rec.get("steps") or {}).get(step)
        if entry is None:  # never ran: the plant failed to load, timed out or killed its worker
            out.append({"classname": cls, "name": f"{name}.{step}", "time": 0.0, "tag": "error",
                        "message": rec.get("error") or "step did not run", "numbers": {}})
            continue
        out.append({"classname": cls, "name": f"{name}.{step}", "time": float(entry.get("seconds") or 0.0),
                    "tag": _STATUS_TAG.get(entry.get("status")), "message": entry.get("message") or "",
                    "numbers": entry.get("numbers") or {}, "traceback": entry.get("traceback")})
    return out


def junit_xml(result: Any, *, suite_name: str = "higs batch") -> str:
    """The JUnit XML document (text) of a :class:`higs_cli.batch.core.BatchResult`."""
    from higs_cli.io.serialize import to_jsonable

    cases = [c for rec in result.records for c in _cases(rec, tuple(result.steps))]
    n_fail = sum(c["tag"] == "failure" for c in cases)
    n_err = sum(c["tag"] == "error" for c in cases)
    n_skip = sum(c["tag"] == "skipped" for c in cases)
    total = sum(c["time"] for c in cases)
    counts = {"tests": str(len(cases)), "failures": str(n_fail), "errors": str(n_err),
              "skipped": str(n_skip), "time": f"{total:.3f}"}
    root = ET.Element("testsuites", {"name": suite_name, **counts})
    suite = ET.SubElement(root, "testsuite", {
        "name": suite_name, **counts,
        "timestamp": time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime()),
        "hostname": socket.gethostname()})
    for c in cases:
        tc = ET.SubElement(suite, "testcase", {"classname": _x(c["classname"]), "name": _x(c["name"]),
                                               "time": f"{c['time']:.3f}"})
        if c["tag"] == "skipped":
            ET.SubElement(tc, "skipped", {"message": _x(c["message"])})
        elif c["tag"] is not None:
            kind = "VerdictMismatch" if c["tag"] == "failure" else "BatchError"
            el = ET.SubElement(tc, c["tag"], {"message": _x(c["message"][:500]), "type": kind})
            el.text = _x(c.get("traceback") or c["message"])
        if c["numbers"]:
            ET.SubElement(tc, "system-out").text = json.dumps(to_jsonable(c["numbers"]), sort_keys=True)
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
