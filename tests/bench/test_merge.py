"""`finbench merge` (issue 19): one MCAP per campaign with every message, schema, metadata record and attachment of
its gait files, read back by the plain mcap reader and by `finbench extract` to the directory's dataset."""

from __future__ import annotations

import subprocess
import sys
from collections import Counter
from pathlib import Path

import pandas as pd
from mcap.reader import make_reader

from analysis.dataset import read_table
from tests.analysis.sim_campaign import run_campaign
from tests.domain.test_recording_format import CAMPAIGN


def finbench(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


def _contents(paths: list[Path]) -> tuple[Counter, Counter, Counter, Counter]:
    """Message counts per topic, schemas, metadata records and attachments over files (multisets)."""
    counts: Counter = Counter()
    schemas: Counter = Counter()
    metadata: Counter = Counter()
    attachments: Counter = Counter()
    for path in paths:
        with open(path, "rb") as fh:
            reader = make_reader(fh)
            s = reader.get_summary()
            for cid, n in s.statistics.channel_message_counts.items():
                counts[s.channels[cid].topic] += n
            schemas.update({(x.name, x.encoding, bytes(x.data)) for x in s.schemas.values()})
            metadata.update((m.name, tuple(sorted(m.metadata.items()))) for m in reader.iter_metadata())
            attachments.update((a.name, a.media_type, bytes(a.data)) for a in reader.iter_attachments())
    return counts, schemas, metadata, attachments


def test_merge_keeps_everything_and_extracts_to_the_same_dataset(tmp_path: Path) -> None:
    campaign = run_campaign(tmp_path / "c", CAMPAIGN.replace("stroke_amplitude_deg = [30]",
                                                             "stroke_amplitude_deg = [20, 30]"))
    gaits = sorted(campaign.glob("*.mcap"))
    assert len(gaits) == 4
    r = finbench("merge", str(campaign), "-o", "campaign.mcap", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    merged = tmp_path / "campaign.mcap"
    counts, schemas, metadata, attachments = _contents(gaits)
    m_counts, m_schemas, m_metadata, m_attachments = _contents([merged])
    assert m_counts == counts and sum(m_counts.values()) > 1000
    assert set(m_schemas) == set(schemas)  # each distinct schema once
    merge_record = [k for k in m_metadata if k[0] == "finbench_merge"]
    assert len(merge_record) == 1 and m_metadata - Counter(merge_record) == metadata
    assert m_attachments == attachments
    with open(merged, "rb") as fh:  # the plain reader reads every message, in log-time order
        log = [m.log_time for _, _, m in make_reader(fh).iter_messages(log_time_order=True)]
    assert len(log) == sum(counts.values()) and log == sorted(log)
    # the dataset from the merged file equals the directory's
    for name, source in (("dir", campaign), ("merged", merged)):
        r = finbench("extract", str(source), "-o", name, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
    for table in ("gaits", "cycles"):
        a = read_table(tmp_path / "dir", table).sort_values(["gait_id"]).reset_index(drop=True)
        b = read_table(tmp_path / "merged", table).sort_values(["gait_id"]).reset_index(drop=True)
        assert len(a) == len(b) > 0
        pd.testing.assert_frame_equal(a, b, check_like=True)


def test_merge_refuses_to_overwrite(tmp_path: Path) -> None:
    (tmp_path / "campaign.mcap").write_bytes(b"keep")
    (tmp_path / "c").mkdir()
    r = finbench("merge", "c", "-o", "campaign.mcap", cwd=tmp_path)
    assert r.returncode == 1 and "exists" in r.stderr and (tmp_path / "campaign.mcap").read_bytes() == b"keep"


def test_merge_outputs_and_merged_inputs_are_refused_and_merged_files_read_right(tmp_path: Path) -> None:
    import shutil

    campaign = run_campaign(tmp_path / "c", CAMPAIGN)
    gaits = sorted(campaign.glob("*.mcap"))
    for out, words in (("c/campaign.mcap", "inside"), ("m.txt", ".mcap"), ("", "file name")):
        r = finbench("merge", "c", "-o", out, cwd=tmp_path)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 1 and len(lines) == 1 and words in lines[0], (out, r.stderr)
    assert sorted(campaign.glob("*.mcap")) == gaits and not (tmp_path / "m.txt").exists()
    r = finbench("merge", "c", "-o", "m1.mcap", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    # finbench's own readers take the merged file for what it is (one channel per topic per gait), not damaged
    r = finbench("status", "m1.mcap", cwd=tmp_path)
    assert r.returncode == 0 and f"merged campaign file (`finbench merge`) with {len(gaits)} gaits" in r.stdout
    mm = tmp_path / "mm"
    mm.mkdir()
    shutil.copy(tmp_path / "m1.mcap", mm)
    r = finbench("verify", "mm", cwd=tmp_path)
    assert r.returncode == 0 and "damaged" not in r.stdout + r.stderr, r.stdout + r.stderr
    r = finbench("view", "m1.mcap", "--save", "m1.rrd", cwd=tmp_path)
    assert r.returncode == 0 and (tmp_path / "m1.rrd").read_bytes()[:4] == b"RRF2", r.stderr
    # a merged file is no merge input, and beside the gait files it holds extraction refuses to count them twice
    r = finbench("merge", "mm", "-o", "mmm.mcap", cwd=tmp_path)
    assert r.returncode == 1 and "merged campaign file" in r.stderr and not (tmp_path / "mmm.mcap").exists()
    for g in gaits:
        shutil.copy(g, mm)
    r = finbench("extract", "mm", "-o", "ds", cwd=tmp_path)
    assert r.returncode != 0 and "twice" in r.stderr.strip().splitlines()[-1] and not (tmp_path / "ds").exists()
    # the campaign given twice, as its folder and as its merged file: the refusal names the file, not its folder
    r = finbench("extract", "c", "m1.mcap", "-o", "ds2", cwd=tmp_path)
    last = r.stderr.strip().splitlines()[-1]
    assert r.returncode != 0 and last.startswith("Error: m1.mcap and ") and "give it once" in last, r.stderr
