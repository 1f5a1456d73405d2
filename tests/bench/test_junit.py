"""JUnit XML for CI (issue 19): `finbench run/resume/status --junit` validated against the schema CI servers read,
counting every gait of a sim:// campaign with an injected fault, and of a replay-driven run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import xmlschema
from junitparser import Failure, JUnitXml, Skipped

from bench import journal as jn

ROOT = Path(__file__).resolve().parents[2]
XSD = Path(__file__).with_name("data") / "junit-10.xsd"
SAMPLES = ROOT / "recordings" / "rigid" / "backward"

#: dropped bytes (seeded) fail some gaits on sample loss; the skip policy skips the unattainable ones
CAMPAIGN = """\
[campaign]
id = "junit-test"
material = "rigid"
fin_id = "fin-test"
operator = "ci"
device = "sim://rigid?seed=4&speed=max&drop=1.5e-5&fault_seed=3"

[sampling]
sample_rate_hz = 200
block_samples = 20
calibrated_hz = 0

[tare]
samples = 100

[gait]
cycles = 3
settle_s = 0.2
rest_s = 0.3
retries = 0
max_consecutive_failed_gaits = 0

[attainable]
policy = "skip"

[grid]
stroke_amplitude_deg = [15, 30, 55]
pitch_amplitude_deg = [15]
frequency_hz = [1.5, 2.0]
stroke_pitch_offset_deg = [0]
"""


def finbench(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


def _check(xml_path: Path, out: Path) -> JUnitXml:
    """Valid against the schema, and one testcase per journal gait with the journal's outcome."""
    xmlschema.XMLSchema(XSD).validate(xml_path)
    xml = JUnitXml.fromfile(str(xml_path))
    suites = list(xml)
    state = jn.read(out)
    cid = state.header["campaign_id"]
    suite = next(s for s in suites if s.name in (f"{cid} ({out})", f"{cid} ({out.name})"))
    cases = {c.name: c for c in suite}
    assert set(cases) == set(state.gaits)
    for gait_id, entry in state.gaits.items():
        result = cases[gait_id].result
        if entry.state == "done":
            assert result == [] and cases[gait_id].is_passed, gait_id
        elif entry.state == "failed":
            assert isinstance(result[0], Failure) and result[0].message == entry.reason, gait_id
        else:
            assert isinstance(result[0], Skipped), gait_id
    groups = state.by_state()
    assert suite.tests == len(state.gaits)
    assert suite.failures == len(groups["failed"]) and suite.errors == 0
    assert suite.skipped == len(groups["skipped"]) + len(groups["pending"]) + len(groups["running"])
    return xml


def test_a_campaign_with_an_injected_fault_is_counted_gait_by_gait(tmp_path: Path) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text(CAMPAIGN)
    r = finbench("run", str(cfg), "--out", "d", "--yes", "--junit", "run.xml", cwd=tmp_path)
    assert r.returncode != 0  # a failed gait: the run says so in its exit code
    xml = _check(tmp_path / "run.xml", tmp_path / "d")
    groups = jn.read(tmp_path / "d").by_state()
    assert groups["failed"] and groups["skipped"] and groups["done"]  # the fault really failed a gait
    suite = next(iter(xml))
    props = {p.name: p.value for p in suite.properties()}
    assert props["complete"] == "false" and props["material"] == "rigid"
    # status writes the same file from the journal alone; a QA flag of a done gait is a suite property
    r = finbench("status", "d", "--junit", "status.xml", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    again = _check(tmp_path / "status.xml", tmp_path / "d")
    assert [c.name for c in next(iter(again))] == [c.name for c in suite]
    flagged = [k for k in props if k.startswith("qa_flags.")]
    assert all(k[len("qa_flags."):] in {e.gait_id for e in groups["done"]} for k in flagged)
    assert all("qa_flags:" in (c.system_out or "") for c in suite if c.is_passed)
    # time: the device seconds the samples span (the session's first gait starts at 1 kHz, before CONFIGURE)
    from bench.junit import span_s
    from domain.recording.reader import read_recording

    first = min(groups["done"], key=lambda e: e.index)
    for c in suite:
        entry = jn.read(tmp_path / "d").gaits[c.name]
        if c.is_passed:
            assert abs(c.time - span_s(read_recording(tmp_path / "d" / entry.file).t_us)) < 1e-3, c.name
    case = next(c for c in suite if c.name == first.gait_id)
    assert case.time < first.samples / 200 - 0.1  # count / rate would overstate it
    r = finbench("status", str(tmp_path / "d" / first.file), cwd=tmp_path)
    assert r.returncode == 0 and f"samples: {first.samples} ({case.time:.1f} s of device time)" in r.stdout, r.stdout


def test_resume_rewrites_it_and_a_bad_path_is_one_line(tmp_path: Path) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text(CAMPAIGN)
    finbench("run", str(cfg), "--out", "d", "--yes", cwd=tmp_path)
    r = finbench("resume", "d", "--yes", "--device", "sim://rigid?seed=4&speed=max", "--junit", "resume.xml",
                 cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    xml = _check(tmp_path / "resume.xml", tmp_path / "d")
    assert next(iter(xml)).failures == 0
    r = finbench("status", "d", "--junit", str(tmp_path / "missing" / "x.xml"), cwd=tmp_path)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("Error: cannot write") and str(tmp_path / "missing" / "x.xml") in last


def test_a_replay_driven_ci_run(tmp_path: Path) -> None:
    r = finbench("run", str(SAMPLES / "campaign.toml"), "--out", "d", "--device", f"replay://{SAMPLES}?speed=max",
                 "--yes", "--junit", "replay.xml", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    xml = _check(tmp_path / "replay.xml", tmp_path / "d")
    assert next(iter(xml)).tests == 4 and next(iter(xml)).failures == 0
    # every campaign below a folder: one testsuite each
    r = finbench("status", str(SAMPLES.parent), "--junit", "all.xml", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    xmlschema.XMLSchema(XSD).validate(tmp_path / "all.xml")
    assert sorted(s.name for s in JUnitXml.fromfile(str(tmp_path / "all.xml"))) == [
        f"sample-rigid-backward ({SAMPLES})", f"sample-rigid-grid ({SAMPLES.parent / 'grid'})"]


def test_outputs_that_hold_data_are_refused_before_anything_is_written(tmp_path: Path) -> None:
    """--junit and view --save never replace a journal, a campaign file, a recording or a file of another kind,
    nor write inside a campaign directory; a missing folder is refused before the device is connected."""
    camp = tmp_path / "X"
    camp.mkdir()
    journal = camp / jn.JOURNAL_NAME
    journal.write_text('{"kind": "header"}\n')
    (tmp_path / "a.mcap").write_bytes(b"\x89MCAP0\r\nkeep")
    (tmp_path / "b.mcap").write_bytes(b"\x89MCAP0\r\nfinished")
    cfg = tmp_path / "one.toml"
    cfg.write_text(CAMPAIGN)
    cases = [
        (("status", "X", "--junit", "X/journal.jsonl"), journal),
        (("status", "X", "--junit", "X/new.xml"), camp / "new.xml"),
        (("view", "X", "--save", "X/journal.jsonl"), journal),
        (("view", "a.mcap", "--save", "b.mcap"), tmp_path / "b.mcap"),
        (("run", "one.toml", "--out", "D", "--yes", "--junit", "one.toml"), cfg),
        (("run", "one.toml", "--out", "D", "--yes", "--junit", "D/x.xml"), tmp_path / "D" / "x.xml"),
        (("run", "one.toml", "--out", "D", "--yes", "--junit", "nodir/x.xml"), tmp_path / "nodir" / "x.xml"),
    ]
    for args, target in cases:
        before = target.read_bytes() if target.exists() else None
        r = finbench(*args, cwd=tmp_path)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 1 and len(lines) == 1 and lines[0].startswith("Error: "), (args, r.stderr)
        assert str(args[-1]) in lines[0], (args, lines)
        assert (target.read_bytes() if target.exists() else None) == before, args
    assert not (tmp_path / "D").exists()  # refused before the campaign started
    # a JUnit XML finbench wrote may be replaced (CI reruns write the same file)
    r = finbench("status", str(SAMPLES), "--junit", "ok.xml", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = finbench("status", str(SAMPLES), "--junit", "ok.xml", cwd=tmp_path)
    assert r.returncode == 0, r.stderr


def test_a_damaged_or_missing_recording_fails_and_a_folder_of_campaigns_says_which(tmp_path: Path) -> None:
    import shutil

    shutil.copytree(SAMPLES.parent, tmp_path / "rigid")
    back = tmp_path / "rigid" / "backward"
    done = [e for e in jn.read(back).gaits.values() if e.state == "done"]
    damaged, missing = back / done[0].file, back / done[1].file
    data = bytearray(damaged.read_bytes())
    data[len(data) // 2] ^= 0xFF
    damaged.write_bytes(bytes(data))
    missing.unlink()
    r = finbench("status", "rigid", "--junit", "all.xml", cwd=tmp_path)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("Error: 1 of 2 campaign(s)") and str(Path("rigid") / "backward") in last
    assert "grid" not in last and r.stderr.count("changed: ") == 2
    xml = JUnitXml.fromfile(str(tmp_path / "all.xml"))
    xmlschema.XMLSchema(XSD).validate(tmp_path / "all.xml")
    suites = {s.name: s for s in xml}
    assert len(suites) == 2  # one per folder, named apart
    cases = {c.name: c for c in suites[f"sample-rigid-backward ({Path('rigid') / 'backward'})"]}
    for entry, path in ((done[0], damaged), (done[1], missing)):
        (result,) = cases[entry.gait_id].result
        assert isinstance(result, Failure) and str(path.relative_to(tmp_path)) in result.message, result.message
    assert all(c.is_passed for name, c in cases.items() if name not in (done[0].gait_id, done[1].gait_id)
               and jn.read(back).gaits[name].state == "done")


def test_a_killed_campaign_lists_the_gaits_not_run_as_skipped(tmp_path: Path) -> None:
    import json
    import shutil

    shutil.copytree(SAMPLES, tmp_path / "k")
    journal = tmp_path / "k" / jn.JOURNAL_NAME
    lines = journal.read_text().splitlines()
    first_done = next(i for i, line in enumerate(lines) if json.loads(line).get("state") == "done")
    journal.write_text("\n".join(lines[:first_done + 1]) + "\n")  # killed right after the first gait finished
    r = finbench("status", "k", "--junit", "k.xml", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    xmlschema.XMLSchema(XSD).validate(tmp_path / "k.xml")
    (suite,) = list(JUnitXml.fromfile(str(tmp_path / "k.xml")))
    state = jn.read(tmp_path / "k")
    not_run = [g for g, e in state.gaits.items() if e.state not in jn.FINAL_STATES]
    assert len(not_run) == len(state.gaits) - 1 >= 1
    for case in suite:
        if case.name in not_run:
            (result,) = case.result
            assert isinstance(result, Skipped) and result.type == "not_run", case.name
        else:
            assert case.is_passed
    assert suite.skipped == len(not_run)
