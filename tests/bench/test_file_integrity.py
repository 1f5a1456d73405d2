"""Integrity (issue 20): a changed campaign file is named by status, extract, replay, view and verify; one writer per
campaign directory (the lock names its holder, a dead holder's lock is taken over); a fin-sim start failure is one
line with fin-sim's own message and leaves no directory."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from bench.cli import main
from bench.integrity import campaign_problems, check_recording
from bench.lock import LOCK_NAME, CampaignLock, LockError
from domain.checksum import sha256_of
from domain.recording.reader import RecordingError, read_recording
from tests.analysis.recording_factory import write_campaign, write_gait
from tests.cli_refusal import one_error

ROOT = Path(__file__).resolve().parents[2]


def _campaign_dir(tmp: Path) -> Path:
    """Three real recordings journaled done (the journal a run writes: header, gait entries with sha256)."""
    return write_campaign(tmp)


def _alter(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x10
    path.write_bytes(data)


def test_a_changed_campaign_file_is_named_everywhere(tmp_path: Path) -> None:
    d = _campaign_dir(tmp_path)
    assert campaign_problems(d) == []
    r = CliRunner().invoke(main, ["verify", str(d)])
    assert r.exit_code == 0 and "campaign, 3 files checked, intact" in r.output
    victim = sorted(d.glob("*.mcap"))[1]
    _alter(victim)
    problems = campaign_problems(d)
    assert len(problems) == 1 and victim.name in problems[0] and "changed" in problems[0]
    with pytest.raises(RecordingError, match=f"{victim.name}: changed .* against the campaign journal"):
        check_recording(victim)
    for args in (["verify", str(d)], ["status", str(d)], ["status", str(victim)]):
        r = CliRunner().invoke(main, args)
        assert r.exit_code != 0 and victim.name in r.output and "Traceback" not in r.output, args
    out = tmp_path / "ds"
    r = CliRunner().invoke(main, ["extract", str(d), "-o", str(out), "--workers", "1"])
    assert r.exit_code == 0 and f"skipped {victim}" in r.output and "2 gaits" in r.output  # the rest extracted
    r = CliRunner().invoke(main, ["extract", str(d), "-o", str(tmp_path / "ds2"), "--strict", "--workers", "1"])
    assert r.exit_code != 0 and "1 recording(s) skipped (--strict)" in r.output
    # view of the campaign: the changed gait skipped and named, the other two shown
    r = subprocess.run([sys.executable, "-m", "bench", "view", str(d), "--save", str(tmp_path / "c.rrd")], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and f"skipped {victim}" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert "(2 recording(s); 1 damaged skipped" in r.stdout and (tmp_path / "c.rrd").stat().st_size > 0
    # a single damaged file given alone is still refused in one line
    r = subprocess.run([sys.executable, "-m", "bench", "view", str(victim), "--save", str(tmp_path / "v.rrd")],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and victim.name in r.stderr and not (tmp_path / "v.rrd").exists()


def test_a_damaged_recording_is_one_line_never_a_traceback(tmp_path: Path) -> None:
    path = write_gait(tmp_path, cycles=6)
    _alter(path)  # the repro of the issue: a flipped bit that used to pass with changed values
    with pytest.raises(RecordingError) as exc:
        read_recording(path)
    assert "CRC mismatch" in str(exc.value) and "\n" not in str(exc.value)
    path.write_bytes(path.read_bytes()[:-40] + b"\x89MCAP0\r\n")  # a footer that is not one
    with pytest.raises(RecordingError, match="damaged recording"):
        read_recording(path)


def test_dataset_verify_names_the_changed_table(tmp_path: Path) -> None:
    d = _campaign_dir(tmp_path)
    out = tmp_path / "ds"
    assert CliRunner().invoke(main, ["extract", str(d), "-o", str(out), "--workers", "1"]).exit_code == 0
    assert CliRunner().invoke(main, ["verify", str(out)]).exit_code == 0
    _alter(out / "histories.parquet")
    r = CliRunner().invoke(main, ["verify", str(out)])
    assert r.exit_code != 0 and "histories.parquet: changed" in r.output and "gaits.parquet" not in r.output


def test_the_lock_names_its_holder_and_a_dead_holder_is_taken_over(tmp_path: Path) -> None:
    d = tmp_path / "camp"
    first = CampaignLock(d, "run").acquire()
    with pytest.raises(LockError, match=rf"another finbench is writing this campaign: PID {os.getpid()} on .*`run`"):
        CampaignLock(d, "resume").acquire()  # another open file description: refused even in one process
    first.release()
    assert not (d / LOCK_NAME).exists()
    # a lock file left by a process that died (SIGKILL leaves the file; the kernel has dropped the lock)
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)
    (d / LOCK_NAME).write_text(json.dumps({"pid": pid, "host": os.uname().nodename, "command": "run"}))
    lock = CampaignLock(d, "resume").acquire()
    assert lock.recovered.get("pid") == pid
    assert json.loads((d / LOCK_NAME).read_text())["pid"] == os.getpid()
    lock.release()


def test_a_lock_held_by_another_process_refuses_resume_in_one_line(tmp_path: Path) -> None:
    d = _campaign_dir(tmp_path)
    holder = subprocess.Popen([sys.executable, "-c", f"import sys, time; sys.path.insert(0, {str(ROOT)!r}); "
                               f"from bench.lock import CampaignLock; CampaignLock({str(d)!r}, 'run').acquire(); "
                               "print('held', flush=True); time.sleep(60)"], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        before = {p.name: sha256_of(p) for p in d.iterdir() if p.is_file() and p.name != LOCK_NAME}
        r = subprocess.run([sys.executable, "-m", "bench", "resume", str(d), "--yes"], capture_output=True, text=True,
                           timeout=120, cwd=ROOT)
        assert r.returncode != 0 and "Traceback" not in r.stderr
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and f"PID {holder.pid} on" in lines[0], r.stderr
        assert {p.name: sha256_of(p) for p in d.iterdir() if p.is_file() and p.name != LOCK_NAME} == before
    finally:
        holder.kill()
        holder.wait()


def test_resume_without_the_campaign_copy_says_it_is_missing_and_the_fix(tmp_path: Path) -> None:
    d = _campaign_dir(tmp_path)  # a journal and recordings, no DIR/campaign.toml (as if it was deleted)
    before = {p.name: sha256_of(p) for p in d.iterdir()}
    r = CliRunner().invoke(main, ["resume", str(d), "--yes"])
    assert one_error(r) == (f"Error: {d / 'campaign.toml'}: this campaign's copy of its campaign file is missing; "
                            "restore it from the original campaign TOML (or pass that file: --campaign FILE), or "
                            "start a new campaign with `finbench run`")
    assert {p.name: sha256_of(p) for p in d.iterdir()} == before


def test_a_fin_sim_start_failure_is_its_own_message_and_leaves_nothing(tmp_path: Path) -> None:
    if not (ROOT / "firmware" / "build" / "fin-sim").exists():
        pytest.fail("fin-sim is not built: `make -C firmware host`")
    from bench.transport.base import TransportError
    from bench.transport.child import PortProcess

    with pytest.raises(TransportError, match=r"fin-sim did not start: fin-sim: bad option value abc") as exc:
        PortProcess([str(ROOT / "firmware" / "build" / "fin-sim"), "--material", "rigid", "--seed", "abc"], "fin-sim")
    assert "\n" not in str(exc.value)
    (tmp_path / "c.toml").write_text((ROOT / "bench" / "campaign_template.toml").read_text())
    r = subprocess.run([sys.executable, "-m", "bench", "run", "c.toml", "--device", "sim://pdms-1-10?speed=nan",
                        "--out", "d", "--yes"], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "bad speed 'nan'" in r.stderr and not (tmp_path / "d").exists()


def test_verify_names_a_damaged_model_card(tmp_path: Path) -> None:
    """A card that is no longer JSON (a flipped byte) beside its weights is named, not 'not a models folder'."""
    from analysis.models.artifacts import save_model
    from analysis.models.data import load_material
    from analysis.models.training import TrainSettings, train
    from tests.analysis.synthetic_dataset import write_synthetic_dataset

    data = load_material(write_synthetic_dataset(tmp_path / "ds", material="rigid", seed=5, bins=8))
    model, report = train(data, "linear", TrainSettings(), progress=False)
    card = save_model(model, data, report, tmp_path / "models")
    assert CliRunner().invoke(main, ["verify", str(tmp_path / "models")]).exit_code == 0
    raw = bytearray(card.read_bytes())
    raw[10] = 0xFF
    card.write_bytes(raw)
    r = CliRunner().invoke(main, ["verify", str(tmp_path / "models")])
    assert r.exit_code != 0 and f"{card.name}: not a model card" in r.output and "nothing to verify" not in r.output
