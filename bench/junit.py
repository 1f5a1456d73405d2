"""JUnit XML of campaign results for CI (junitparser): one testsuite per campaign, one testcase per gait.

A done gait passes; a failed one carries a <failure> with the journal's reason; a gait the attainable-region policy
skipped, or one not run yet (a halted or stopped campaign), is <skipped> with why; a done gait whose file is
missing or differs from the journal's sha256 is a <failure> naming the file, one that cannot be extracted an
<error>. A suite is named "CAMPAIGN_ID (FOLDER)". The JUnit schema CI servers read
(Jenkins' junit-10.xsd, tests/bench/data/junit-10.xsd) has no properties on a testcase, so each done gait's QA flags
(the extraction's, analysis.quality) are the suite property `qa_flags.GAIT_ID` and a line of the testcase's
system-out. docs/viewing.md, "CI".
"""

from __future__ import annotations

import importlib
import socket
import tomllib
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from junitparser import Error, Failure, JUnitXml, Skipped, TestCase, TestSuite

from bench import journal as jn
from bench import planner as pn
from bench.integrity import FIX
from domain.checksum import changed

#: a recording's path -> its QA flag names and the device seconds its samples span (raises ValueError / OSError
#: when the file cannot be extracted)
QaFlags = Callable[[Path], tuple[list[str], float]]


class JUnitError(RuntimeError):
    """The JUnit file cannot be written; the message names it and the fix."""


def analysis_qa_flags() -> QaFlags | None:
    """The extraction's QA flags of one recording, or None without the analysis package. Loaded by name, as
    bench/cli.py loads the analysis commands: bench does not import the layer above it."""
    try:
        extract = importlib.import_module("analysis.extract")
    except ImportError:
        return None
    from domain.recording.reader import read_recording

    def flags(path: Path) -> tuple[list[str], float]:
        rec = read_recording(path)
        return [f for f in extract.extract_gait(rec).gait["flags"].split(",") if f], span_s(rec.t_us)

    return flags


def span_s(t_us: Any) -> float:
    """Device seconds a gait's samples span (their t_us, plus one period): a session's first gait has samples at
    the default rate before CONFIGURE took effect, so count / rate would be wrong."""
    if len(t_us) == 0:
        return 0.0
    step = float(t_us[-1] - t_us[-2]) if len(t_us) > 1 else 0.0
    return (float(t_us[-1] - t_us[0]) + step) / 1e6


def _sample_rate(directory: Path) -> float:
    try:
        doc = tomllib.loads((directory / "campaign.toml").read_text(encoding="utf-8"))
        return float(doc.get("sampling", {}).get("sample_rate_hz", 1000))
    except (OSError, ValueError, AttributeError):
        return 1000.0


def campaign_suite(directory: str | Path, qa_flags: QaFlags | None = None) -> TestSuite:
    """The testsuite of one campaign directory (its journal; QA flags of each done recording when given)."""
    directory = Path(directory)
    state = jn.read(directory)
    h = state.header
    rate = _sample_rate(directory)
    suite = TestSuite(suite_name(h, directory))
    suite.hostname = socket.gethostname()
    if h.get("created"):
        suite.timestamp = str(h["created"])[:19]
    for key in ("material", "fin_id", "device", "device_id", "firmware_build_id", "calibration"):
        if h.get(key):
            suite.add_property(key, str(h[key]))
    suite.add_property("directory", str(directory))
    planned = bool(h.get("strategy"))  # an adaptive / random plan: complete only once the planner has stopped
    complete = state.complete and (not planned or pn.finished(state))
    suite.add_property("complete", str(complete).lower())
    if state.sessions:
        last = state.sessions[-1]
        suite.add_property("last_session_event", f"{last.get('event', '')} {last.get('reason', '')}".strip())
    classname = f"{h.get('campaign_id', directory.name)}.{h.get('material', '')}".rstrip(".")
    for e in sorted(state.gaits.values(), key=lambda e: e.index):
        case = TestCase(e.gait_id, classname, round(e.samples / rate, 3) if e.samples else 0.0)
        out = [f"state {e.state}, attempts {e.attempts}, samples {e.samples}, lost {e.samples_lost}"]
        problem = changed(directory / (e.file or f"{e.gait_id}.mcap"), e.sha256) if e.state == "done" else None
        if problem is not None:  # journaled done, but the file is missing or differs: not a pass
            out.append(f"file {e.file} sha256 {e.sha256}")
            case.result = [Failure(f"{directory / (e.file or e.gait_id)}: {problem} against the campaign journal; "
                                   f"{FIX}", "recording_damaged")]
        elif e.state == "done":
            out.append(f"file {e.file} sha256 {e.sha256}")
            if qa_flags is not None and e.file:
                try:
                    flags, seconds = qa_flags(directory / e.file)
                    case.time = round(seconds, 3)
                except (ValueError, OSError) as exc:
                    flags = [f"not_extracted ({exc})"]
                    case.result = [Error(f"{directory / e.file}: cannot be extracted: {str(exc).splitlines()[0]}",
                                         "not_extracted")]
                if flags:
                    suite.add_property(f"qa_flags.{e.gait_id}", ",".join(flags))
                out.append("qa_flags: " + (",".join(flags) or "none"))
        elif e.state == "failed":
            case.result = [Failure(e.reason or "failed", "gait_failed")]
        elif e.state == "skipped":
            case.result = [Skipped(e.reason or "skipped by the attainable-region policy", "skipped")]
        else:
            case.result = [Skipped(f"not run: {e.reason or e.state}", "not_run")]
        case.system_out = "\n".join(out)
        suite.add_testcase(case)
    if planned and not pn.finished(state):  # the budget's gaits the planner has not chosen yet have no id
        left = pn.budget_left(state)
        if left:
            case = TestCase(f"remaining budget ({left} gaits)", classname, 0.0)
            case.result = [Skipped(f"not run: {left} gaits of the {h.get('strategy')} plan's budget not chosen yet "
                                   f"(campaign not finished; `finbench resume {directory}` continues)", "not_run")]
            suite.add_testcase(case)
    suite.update_statistics()
    return suite


def suite_name(header: dict, directory: Path) -> str:
    """A testsuite's name: the campaign id and its folder (two folders of one campaign file stay apart)."""
    return f"{header.get('campaign_id', directory.name)} ({directory})"


def find_campaigns(root: str | Path) -> list[Path]:
    """ROOT if it is a campaign directory, else every campaign directory below it (sorted)."""
    root = Path(root)
    if (root / jn.JOURNAL_NAME).exists():
        return [root]
    return sorted(p.parent for p in root.rglob(jn.JOURNAL_NAME))


def write(path: str | Path, directories: Iterable[str | Path], qa_flags: QaFlags | None = None) -> JUnitXml:
    """Write the <testsuites> of the campaign directories to PATH (atomically); JUnitError names the problem."""
    path = Path(path)
    xml = JUnitXml("finbench")
    for d in directories:
        try:
            xml.add_testsuite(campaign_suite(d, qa_flags))
        except jn.JournalError as exc:
            raise JUnitError(f"{exc}; no JUnit file written") from None
    xml.update_statistics()
    # junitparser counts skipped cases on <testsuites> too; the schema CI servers read allows that on <testsuite> only
    xml._elem.attrib.pop("skipped", None)
    tmp = path.with_name(f".{path.name}.partial")
    try:
        xml.write(str(tmp), pretty=True)
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise JUnitError(f"cannot write the JUnit file {path}: {exc.strerror or exc}; give a writable path to "
                         "--junit") from None
    return xml
