"""``junit.xml`` of a sweep: one JUnit test case per run, so any CI system shows the runs.

One ``<testsuite>`` in ``<testsuites>``; each run is a ``<testcase classname="<family>.<condition>"
name="<id>" time="<wall_time>">`` that holds ``<failure message=reason>`` when the run did not
reach, ``<error>`` with the traceback when it raised, timed out or lost its worker twice, and
``<skipped>`` when the case is expected to fail and did (a run expected to fail that succeeded
passes, with a note in ``<system-out>``). Built with :mod:`xml.etree.ElementTree`, which escapes
every attribute and text.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections import Counter
from collections.abc import Sequence
from typing import Any

from sim.sweep.report import ERROR, EXPECTED, FAILED, UNEXPECTED_PASS, verdict

# Characters XML 1.0 cannot hold (control characters in a traceback would make the file invalid).
_INVALID = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\ufffe\uffff]")


def _clean(text: Any) -> str:
    return _INVALID.sub("?", "" if text is None else str(text))


def _details(record: dict[str, Any]) -> str:
    keys = ("position_error", "heading_error_deg", "spl", "lateral_rmse", "replans", "worker",
            "seed", "key", "false_success", "bumps", "kidnaps", "lighting", "obstacles", "camera")
    return "\n".join(f"{k}: {record.get(k)}" for k in keys)


def testcase(record: dict[str, Any]) -> ET.Element:
    """The ``<testcase>`` of one run record."""
    case = ET.Element("testcase", classname=_clean(f"{record.get('family')}."
                                                   f"{record.get('condition')}"),
                      name=_clean(record["id"]), time=f"{record.get('wall_time') or 0.0:.3f}")
    v, reason = verdict(record), _clean(record.get("reason") or "")
    if v == FAILED:
        kind = "false success" if record.get("false_success") else "not reached"
        ET.SubElement(case, "failure", message=reason, type=kind).text = \
            _clean(_details(record))
    elif v == ERROR:
        ET.SubElement(case, "error", message=reason, type="error").text = \
            _clean(record.get("traceback") or reason)
    elif v == EXPECTED:
        why = record.get("expect_reason") or "expected to fail"
        ET.SubElement(case, "skipped", message=_clean(f"expected failure ({why}): {reason}"))
    elif v == UNEXPECTED_PASS:
        ET.SubElement(case, "system-out").text = _clean(
            f"unexpectedly passed: the case is expected to fail "
            f"({record.get('expect_reason') or 'no reason given'})")
    return case


def junit_xml(records: Sequence[dict[str, Any]], *, suite: str) -> ET.ElementTree:
    """The JUnit document of a sweep; ``.write(path)`` it."""
    counts = Counter(verdict(r) for r in records)
    total_time = sum(r.get("wall_time") or 0.0 for r in records)
    attrs = {"name": _clean(f"topo-nav sweep {suite}"), "tests": str(len(records)),
             "failures": str(counts[FAILED]), "errors": str(counts[ERROR]),
             "skipped": str(counts[EXPECTED]), "time": f"{total_time:.3f}"}
    root = ET.Element("testsuites", {k: v for k, v in attrs.items() if k != "skipped"})
    suite_el = ET.SubElement(root, "testsuite", attrs)
    for r in sorted(records, key=lambda r: str(r["id"])):
        suite_el.append(testcase(r))
    ET.indent(root)
    return ET.ElementTree(root)
