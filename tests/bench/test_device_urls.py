"""Device URLs are checked before a run makes anything: unknown schemes, missing recordings and ports, bad options."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from bench.transport import TransportError, check_url

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(("url", "says"), [
    ("ftp://somewhere", "unknown device URL scheme"),
    ("replay:///no/such/recording", "no such recording"),
    ("replay://" + str(ROOT / "README.md"), "not a recording"),
    ("replay://" + str(ROOT / "recordings"), "not a campaign directory"),
    ("replay://" + str(ROOT / "recordings/rigid/grid") + "?sped=2", "unknown option 'sped'"),
    ("/dev/ttyACM97", "no serial port /dev/ttyACM97"),
    ("sim://unobtainium", "unobtainium"),
])
def test_a_bad_url_is_one_line_naming_the_problem(url: str, says: str) -> None:
    with pytest.raises(TransportError, match=says) as exc:
        check_url(url)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("url", [
    "replay://" + str(ROOT / "recordings/rigid/grid"), "sim://rigid?seed=1&speed=max", "loop://",
])
def test_good_urls_pass(url: str) -> None:
    check_url(url)


def test_run_against_a_missing_recording_makes_no_campaign_directory(tmp_path: Path) -> None:
    run = [sys.executable, "-m", "bench"]
    subprocess.run([*run, "campaign", "init", "c.toml"], cwd=tmp_path, check=True, capture_output=True)
    r = subprocess.run([*run, "run", "c.toml", "--out", "d", "--yes", "--device", "replay:///no/such"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "no such recording" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "d").exists()
