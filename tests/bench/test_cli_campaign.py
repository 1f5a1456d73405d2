"""`finbench campaign init/check` through the real console command: files written, errors clear, nothing lost."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

FINBENCH = [sys.executable, "-m", "bench"]


def finbench(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*FINBENCH, *args], cwd=cwd, capture_output=True, text=True, timeout=60)


def test_init_writes_a_file_that_check_accepts(tmp_path: Path) -> None:
    r = finbench("campaign", "init", "c.toml", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "c.toml").read_text()
    assert "# " in text and "[grid]" in text
    r = finbench("campaign", "check", "c.toml", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "864 gaits" in r.stdout


def test_init_refuses_to_overwrite(tmp_path: Path) -> None:
    target = tmp_path / "c.toml"
    target.write_text("precious\n")
    r = finbench("campaign", "init", "c.toml", cwd=tmp_path)
    assert r.returncode != 0
    assert "exists" in r.stderr and "--force" in r.stderr
    assert target.read_text() == "precious\n"


def _check_error(tmp_path: Path, text: str) -> subprocess.CompletedProcess[str]:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    r = finbench("campaign", "check", "bad.toml", cwd=tmp_path)
    assert path.read_text() == text  # nothing overwritten
    assert r.returncode != 0
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr  # one clear line, no traceback
    assert "bad.toml" in lines[0]
    return r


def test_wrong_typed_key_gives_one_clear_line(tmp_path: Path) -> None:
    finbench("campaign", "init", "c.toml", cwd=tmp_path)
    text = (tmp_path / "c.toml").read_text().replace("cycles = 10 ", 'cycles = "ten" ')
    r = _check_error(tmp_path, text)
    assert "'gait.cycles' must be an integer" in r.stderr


def test_bad_choice_names_the_allowed_values(tmp_path: Path) -> None:
    finbench("campaign", "init", "c.toml", cwd=tmp_path)
    text = (tmp_path / "c.toml").read_text().replace('mode = "table"', 'mode = "zigzag"')
    r = _check_error(tmp_path, text)
    assert "'order.mode'" in r.stderr and "table, shuffled, blocked" in r.stderr


def test_malformed_toml_gives_one_clear_line(tmp_path: Path) -> None:
    r = _check_error(tmp_path, "[campaign]\nmaterial = \n")
    assert "not valid TOML" in r.stderr


def test_missing_file(tmp_path: Path) -> None:
    r = finbench("campaign", "check", "nope.toml", cwd=tmp_path)
    assert r.returncode != 0 and "nope.toml" in r.stderr


def test_a_sim_url_without_a_known_material_says_so_and_writes_nothing(tmp_path: Path) -> None:
    from click.testing import CliRunner

    from bench.cli import main
    from tests.cli_refusal import one_error

    assert finbench("campaign", "init", "c.toml", cwd=tmp_path).returncode == 0
    campaign = str(tmp_path / "c.toml")
    for url, material in (("sim://", ""), ("sim://nofin", "nofin")):  # was "... the device sim:// simulates ; ..."
        says = (f"Error: unknown material '{material}' in {url} (valid: pdms-1-10, pdms-1-20, rigid); this "
                "campaign's fin is pdms-1-10: give --device sim://pdms-1-10")
        assert one_error(CliRunner().invoke(main, ["campaign", "check", campaign, "--device", url])) == says
        out = tmp_path / "d"
        res = CliRunner().invoke(main, ["run", campaign, "--out", str(out), "--device", url, "--yes"])
        assert one_error(res) == says and not out.exists()


def test_a_block_as_long_as_the_watchdog_is_refused_against_the_simulator(tmp_path: Path) -> None:
    from click.testing import CliRunner

    from bench.cli import main
    from tests.cli_refusal import one_error

    assert finbench("campaign", "init", "c.toml", cwd=tmp_path).returncode == 0
    text = (tmp_path / "c.toml").read_text()
    slow = tmp_path / "slow.toml"  # 20 samples at 10 Hz, both in range: run stopped at cycle 0 with WATCHDOG_TRIP
    slow.write_text(text.replace("sample_rate_hz = 1000", "sample_rate_hz = 10"))
    says = ("Error: sampling.block_samples = 20 at sampling.sample_rate_hz = 10 is one block every 2000 ms, not "
            "shorter than sampling.watchdog_ms = 1000: sim://pdms-1-10 would stop with WATCHDOG_TRIP (one heartbeat "
            "per block); lower block_samples, or raise sample_rate_hz or watchdog_ms")
    assert one_error(CliRunner().invoke(main, ["campaign", "check", str(slow), "--device", "sim://pdms-1-10"])) == says
    out = tmp_path / "d"
    res = CliRunner().invoke(main, ["run", str(slow), "--out", str(out), "--device", "sim://pdms-1-10", "--yes"])
    assert one_error(res) == says and not out.exists()
