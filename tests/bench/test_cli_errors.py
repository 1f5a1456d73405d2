"""Ordinary mistakes end in one line, no traceback and a non-zero exit (issue 18, item 8), and the surprises of
item 9: where `run --view` writes, the viewer check per platform, `finbench ports`, the log, colours, the bar."""

from __future__ import annotations

import io
import logging
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from bench import logs
from bench.campaign import parse, plan
from bench.cli_ports import by_id_links, likely_line, rows
from bench.live_view import has_display
from bench.progress import TerminalUI
from domain.recording.can_frames import CapturedFrame, write_capture

ROOT = Path(__file__).resolve().parents[2]
SMALL = """
[campaign]
material = "rigid"
fin_id = "fin-e"
operator = "pytest"
device = "sim://rigid?seed=1&speed=max"
[gait]
cycles = 2
rest_s = 0.1
settle_s = 0.1
[grid]
frequency_hz = [2.0]
stroke_amplitude_deg = [15, 25]
pitch_amplitude_deg = [15]
stroke_pitch_offset_deg = [0]
"""


def finbench(*args: str, cwd: Path, env: dict[str, str] | None = None,
             stdin: int | None = subprocess.DEVNULL) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300, stdin=stdin, env={**os.environ, **(env or {})})


def one_line(r: subprocess.CompletedProcess[str]) -> str:
    """The one error line (warnings said before it, such as the nominal-scaling one, aside)."""
    assert r.returncode != 0, r.stdout
    assert "Traceback" not in r.stderr + r.stdout, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and not ln.startswith("warning: ")]
    assert len(lines) == 1, r.stderr
    return lines[0]


def test_decode_into_a_closed_pipe_exits_quietly(tmp_path: Path, valid_vectors: list[dict]) -> None:
    capture = tmp_path / "capture.bin"
    capture.write_bytes(b"".join(bytes.fromhex(v["hex"]) for v in valid_vectors) * 300)  # far more than a pipe holds
    r = subprocess.run(["bash", "-c", f"set -o pipefail; '{sys.executable}' -m bench decode '{capture}' | head -1"],
                       cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode != 0  # decode's own status (pipefail): 1
    assert len(r.stdout.splitlines()) == 1
    assert r.stderr == ""  # no traceback, no "cannot read FILE: Broken pipe", no "Exception ignored"


def test_can_export_refuses_a_missing_folder_and_a_bad_path_is_one_line(tmp_path: Path) -> None:
    recording = tmp_path / "capture.mcap"
    frames = [CapturedFrame(1.0 + i / 1000, "rx", 0x100 + i, bytes([i, 1, 2]), False) for i in range(5)]
    with open(recording, "wb") as fh:
        write_capture(fh, frames)
    # a missing folder is refused, as merge refuses it (issue 19 review): no folder is made for a mistyped path
    line = one_line(finbench("can-export", str(recording), "-o", "newdir/sub/x.blf", cwd=tmp_path))
    assert "cannot write newdir/sub/x.blf" in line and "does not exist" in line and not (tmp_path / "newdir").exists()
    ok = finbench("can-export", str(recording), "-o", "x.blf", cwd=tmp_path)
    assert ok.returncode == 0 and "wrote 5 frames" in ok.stdout, ok.stderr
    (tmp_path / "afile").write_text("not a folder")
    line = one_line(finbench("can-export", str(recording), "-o", "afile/x.asc", cwd=tmp_path))
    assert "cannot write afile/x.asc" in line


def test_can_export_of_a_recording_without_can_frames_is_one_error_line(tmp_path: Path) -> None:
    from click.testing import CliRunner

    from bench.cli import main
    from tests.cli_refusal import one_error

    recording = tmp_path / "serial.mcap"
    with open(recording, "wb") as fh:
        write_capture(fh, [])
    out, dbc = tmp_path / "x.blf", tmp_path / "x.dbc"  # was a bare line without `Error:`, exit 2
    line = one_error(CliRunner().invoke(main, ["can-export", str(recording), "-o", str(out), "--dbc", str(dbc)]))
    assert line == (f"Error: {recording}: no CAN frames recorded (it was not made over can://); export a recording "
                    "made with a can:// device (nothing was written)")
    assert not out.exists() and not dbc.exists()


@pytest.mark.usefixtures("fin_sim")
def test_run_without_yes_on_a_non_interactive_stdin_says_add_yes(tmp_path: Path) -> None:
    (tmp_path / "c.toml").write_text(SMALL)
    for command in (["run", "c.toml", "--out", "d"],):
        line = one_line(finbench(*command, cwd=tmp_path))
        assert "add --yes" in line and "stdin is not one" in line and "Aborted" not in line
    assert not (tmp_path / "d").exists()


@pytest.mark.usefixtures("fin_sim")
def test_run_view_without_a_display_says_where_the_rrd_goes_and_how_big(tmp_path: Path) -> None:
    (tmp_path / "c.toml").write_text(SMALL)
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run([sys.executable, "-m", "bench", "run", "c.toml", "--out", "d", "--yes", "--view"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL, env=env)
    assert r.returncode == 0, r.stderr
    line = next(ln for ln in r.stderr.splitlines() if "live view" in ln)
    assert "saved to d/live.rrd, about " in line and "`rerun d/live.rrd`" in line
    said = line.split("about ")[1].split(" for this run")[0]
    number, unit = said.split()
    expected = float(number) * {"kB": 1e3, "MB": 1e6, "GB": 1e9, "B": 1}[unit]
    actual = (tmp_path / "d" / "live.rrd").stat().st_size
    assert 0.5 < actual / expected < 2.0, (actual, expected)
    assert "live view: no display here" in (tmp_path / "d" / "finbench.log").read_text()


def test_the_viewer_check_knows_macos_windows_and_ssh() -> None:
    assert has_display("darwin", {}) and has_display("win32", {}) and has_display("cygwin", {})
    assert not has_display("darwin", {"SSH_CONNECTION": "1.2.3.4 5 6.7.8.9 22"})
    assert has_display("darwin", {"SSH_CONNECTION": "x", "DISPLAY": ":10"})  # X forwarding
    assert not has_display("linux", {}) and has_display("linux", {"WAYLAND_DISPLAY": "wayland-0"})
    assert has_display("linux", {"DISPLAY": ":0"})


def _port(device: str, vid: int | None = None, pid: int | None = None, serial: str | None = None,
          description: str = "n/a") -> SimpleNamespace:
    return SimpleNamespace(device=device, vid=vid, pid=pid, serial_number=serial, description=description)


def test_ports_show_by_id_serial_and_vidpid_under_a_header(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    by_id = tmp_path / "by-id"
    by_id.mkdir()
    target = tmp_path / "ttyACM1"
    target.write_text("")
    (by_id / "usb-STMicroelectronics_FinCtl_3276385A3331-if00").symlink_to(target)
    found = [_port("/dev/ttyS0"), _port(str(target), 0x0483, 0x5740, "3276385A3331", "FinCtl CDC")]
    table = rows(found, by_id_links(by_id))
    acm = next(r for r in table if r["port"] == str(target))
    assert acm["vidpid"] == "0483:5740" and acm["serial"] == "3276385A3331"
    assert acm["by_id"].endswith("usb-STMicroelectronics_FinCtl_3276385A3331-if00")
    line = likely_line(table)
    assert line.startswith(f"likely fin controller: {target} (likely the fin controller (STMicroelectronics")
    assert "serial 3276385A3331" in line and f"use --device {acm['by_id']}" in line and "after a replug" in line
    assert likely_line(rows([_port("/dev/ttyS0")], {})).startswith("likely fin controller: none recognised")

    from click.testing import CliRunner

    from bench import cli_ports

    monkeypatch.setattr("serial.tools.list_ports.comports", lambda: found)
    monkeypatch.setattr(cli_ports, "BY_ID", by_id)
    monkeypatch.setattr(cli_ports, "by_id_links", lambda directory=by_id: by_id_links(by_id))
    out = CliRunner().invoke(cli_ports.ports).output.splitlines()
    assert out[0].split() == ["PORT", "VID:PID", "SERIAL", "DESCRIPTION"]
    assert any(ln.strip().startswith("by-id: ") for ln in out) and out[-1].startswith("likely fin controller: ")


def test_warnings_are_coloured_on_a_terminal_unless_no_color(monkeypatch: pytest.MonkeyPatch) -> None:
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.delenv("NO_COLOR", raising=False)
    assert logs.styled("warning: x", logging.WARNING, Tty()) == "\x1b[33mwarning: x\x1b[0m"  # yellow
    assert logs.styled("error: x", logging.ERROR, Tty()) == "\x1b[31m\x1b[1merror: x\x1b[0m"  # bold red
    assert logs.styled("warning: x", logging.WARNING, io.StringIO()) == "warning: x"  # not a terminal
    assert logs.styled("note", logging.INFO, Tty()) == "note"
    monkeypatch.setenv("NO_COLOR", "")
    assert logs.styled("warning: x", logging.WARNING, Tty()) == "warning: x"


def test_the_progress_bar_names_its_warnings() -> None:
    stream = io.StringIO()
    ui = TerminalUI(interactive=False, stream=stream)
    step = plan(parse(SMALL))[0]
    ui.start(2, 0)
    ui.gait(step, 1)
    ui.warn(f"{step.gait_id}: 3 of 2000 samples missing (0 inside the gait)")
    assert ui.bar is not None
    postfix = ui.bar.postfix or ""
    assert postfix.startswith("g0000_f2.000_s15_p15_o0_fwd warnings 1 (last: g0000_f2.000_s15_p15_o0_fwd: 3 of 2000")
    ui.close()
    assert "warning: g0000_f2.000_s15_p15_o0_fwd: 3 of 2000 samples missing" in stream.getvalue()


def test_verbose_and_log_file(tmp_path: Path) -> None:
    log = tmp_path / "x.log"
    r = finbench("-v", "--log-file", str(log), "status", str(tmp_path / "missing"), cwd=tmp_path)
    assert r.returncode == 2 and "does not exist" in r.stderr  # a usage error, shown as click shows it
    r = finbench("--log-file", str(log), "campaign", "check", "nope.toml", cwd=tmp_path)
    assert r.returncode == 1
    assert "ERROR   finbench: nope.toml: cannot read the campaign file" in log.read_text()
    bad = finbench("campaign", "check", "nope.toml", cwd=tmp_path, env={"NO_COLOR": "1"})
    assert bad.stderr.startswith("Error: nope.toml") and "\x1b[" not in bad.stderr


def test_log_file_refuses_a_file_that_is_not_a_finbench_log(tmp_path: Path) -> None:
    campaign = tmp_path / "c.toml"  # `--log-file c.toml run c.toml` appended log lines to the campaign file itself
    campaign.write_text(SMALL)
    r = finbench("--log-file", "c.toml", "campaign", "check", "nope.toml", cwd=tmp_path)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert [ln for ln in r.stderr.splitlines() if ln.startswith("Error:")] == [
        "Error: Invalid value for '--log-file': c.toml exists and is not a log finbench wrote; give another "
        "--log-file or delete it first (nothing was written)"]
    assert campaign.read_text() == SMALL
    log = tmp_path / "x.log"  # a log finbench wrote is still appended to
    for _ in range(2):
        assert finbench("--log-file", str(log), "campaign", "check", "nope.toml", cwd=tmp_path).returncode == 1
    assert log.read_text().count("cannot read the campaign file") == 2


@pytest.mark.parametrize(("args", "says"), [
    (["--cycles", "0"], "Error: Invalid value for '--cycles': 0 is not in the range x>=1."),
    (["--seed", "-1"], "Error: Invalid value for '--seed': -1 is not in the range 0<=x<=9223372036854775807.")])
def test_demo_refuses_bad_numbers_before_it_starts(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, args: list[str],
                                                   says: str) -> None:
    from click.testing import CliRunner

    from bench import demo
    from bench.cli import main
    from tests.cli_refusal import one_error

    def started(*_: object) -> None:  # --cycles 0 ran the campaigns for minutes, then failed at the closed loop
        raise AssertionError("the demo started")

    monkeypatch.setattr(demo, "write_campaigns", started)
    out = tmp_path / "demo-out"
    assert one_error(CliRunner().invoke(main, ["demo", "--out", str(out), *args])) == says
    assert not out.exists()


def test_status_lists_the_first_gaits_not_done_not_all_of_them(tmp_path: Path) -> None:
    from bench import journal as jn

    header = {"campaign_id": "c", "material": "rigid", "fin_id": "f", "device": "/dev/ttyACM0", "total": 30}
    jn.Journal.create(tmp_path / "d", header, [jn.GaitEntry(i, f"g{i:04d}") for i in range(30)])
    out = finbench("status", "d", cwd=tmp_path).stdout.splitlines()
    assert sum(ln.startswith("g00") for ln in out) == 20
    assert out[-1] == "... and 10 more not done (`finbench status d --all` lists every gait)"
    assert sum(ln.startswith("g00") for ln in finbench("status", "d", "--all", cwd=tmp_path).stdout.splitlines()) == 30
