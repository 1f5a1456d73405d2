"""Device URLs are checked before a run makes anything: unknown schemes, missing recordings and ports, bad options."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from bench.transport import DeviceUrl, TransportError, check_url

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


def test_a_device_url_is_parsed_once_into_a_value_equal_by_scheme_target_and_options() -> None:
    a = DeviceUrl.parse("sim://pdms-1-10?seed=1&speed=max")
    b = DeviceUrl.parse("sim://pdms-1-10?speed=max&seed=1")
    assert a == b and hash(a) == hash(b) and a.text != b.text
    assert (a.scheme, a.target, a.options) == ("sim", "pdms-1-10", (("seed", "1"), ("speed", "max")))
    assert str(b) == "sim://pdms-1-10?speed=max&seed=1" and b.option("seed") == "1" and b.option("x") is None
    assert DeviceUrl.parse(a) is a
    assert a != DeviceUrl.parse("sim://pdms-1-10?seed=2&speed=max")
    assert a != DeviceUrl.parse("sim://rigid?seed=1&speed=max") != DeviceUrl.parse("replay://rigid?seed=1&speed=max")
    assert a != DeviceUrl.parse("sim://pdms-1-10?seed=1")
    port = DeviceUrl.parse("/dev/ttyACM0")
    assert (port.scheme, port.target, port.options) == ("", "/dev/ttyACM0", ())
    assert DeviceUrl.parse("can://slcan//dev/pts/3?node=1").target == "slcan//dev/pts/3"
    with pytest.raises(TransportError, match="malformed device URL"):
        DeviceUrl.parse("sim://[pdms")


@pytest.mark.usefixtures("fin_sim")
def test_resume_compares_the_parsed_url_not_its_text(tmp_path: Path) -> None:
    run = [sys.executable, "-m", "bench"]
    (tmp_path / "c.toml").write_text(RESUME_CAMPAIGN)
    r = subprocess.run([*run, "run", "c.toml", "--out", "d", "--yes"], cwd=tmp_path, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    same = subprocess.run([*run, "resume", "d", "--yes", "--device", "sim://rigid?speed=max&seed=2"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert same.returncode == 0 and "campaign complete: 1 done" in same.stdout, same.stderr
    other = subprocess.run([*run, "resume", "d", "--yes", "--device", "sim://rigid?speed=max&seed=3"], cwd=tmp_path,
                           capture_output=True, text=True, timeout=300)
    assert other.returncode != 0 and "differs from the journal's sim://rigid?seed=2&speed=max" in other.stderr


RESUME_CAMPAIGN = """
[campaign]
material = "rigid"
fin_id = "fin-u"
operator = "pytest"
device = "sim://rigid?seed=2&speed=max"
[gait]
cycles = 2
rest_s = 0.1
settle_s = 0.1
[grid]
frequency_hz = [2.0]
stroke_amplitude_deg = [30]
pitch_amplitude_deg = [20]
stroke_pitch_offset_deg = [0]
directions = ["forward"]
"""
