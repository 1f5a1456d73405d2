"""`finbench extract` and `finbench dataset show` on a directory of real (synthetic) MCAP recordings."""

from __future__ import annotations

import json

import pandas as pd
from click.testing import CliRunner

from analysis.dataset import read_meta, read_table
from bench.cli import main
from domain.checksum import sha256_of
from tests.analysis.recording_factory import write_campaign, write_gait
from tests.cli_refusal import one_error


def _campaign(tmp_path):
    d = tmp_path / "campaign"
    d.mkdir()
    write_gait(d, gait_id="g0000_f1.000_s30_p20_o0_fwd", f=1.0, offset=0.0, seed=1)
    write_gait(d, gait_id="g0001_f1.500_s30_p20_o22.5_fwd", thrust=1.1, seed=2)
    write_gait(d, gait_id="g0002_f1.500_s30_p20_o22.5_fwd", drop_block=100, seed=3)
    good = write_gait(d, gait_id="g0003_f2.000_s25_p15_o45_fwd", f=2.0, stroke=25, pitch=15, offset=45, seed=4)
    data = good.read_bytes()
    (d / "g0004_truncated.mcap").write_bytes(data[: len(data) // 2])
    (d / ".g0005.mcap.partial").write_bytes(b"in progress")
    return d


def test_extract_writes_tables_and_reports_skips_and_flags(tmp_path):
    d = _campaign(tmp_path)
    out = tmp_path / "ds"
    res = CliRunner().invoke(main, ["extract", str(d), "-o", str(out), "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert "4 gaits" in res.stdout
    assert "g0004_truncated.mcap" in res.stderr and "truncated" in res.stderr
    assert "sample_gap 1" in res.stdout
    gaits = read_table(out, "gaits")
    assert sorted(gaits["gait_id"]) == [
        "g0000_f1.000_s30_p20_o0_fwd", "g0001_f1.500_s30_p20_o22.5_fwd",
        "g0002_f1.500_s30_p20_o22.5_fwd", "g0003_f2.000_s25_p15_o45_fwd",
    ]
    assert gaits.set_index("gait_id").loc["g0001_f1.500_s30_p20_o22.5_fwd", "thrust_n"] > 1.0
    hist = pd.read_parquet(out / "histories.parquet")
    assert set(hist["cycle"]) == {-1, 4, 5, 6, 7, 8}
    assert len(read_meta(out)["sources"]) == 4


def test_extract_refuses_to_overwrite_and_strict_fails_on_skip(tmp_path):
    d = _campaign(tmp_path)
    out = tmp_path / "ds"
    out.mkdir()
    (out / "keep.txt").write_text("precious")
    res = CliRunner().invoke(main, ["extract", str(d), "-o", str(out)])
    assert res.exit_code != 0 and "already exists" in res.output
    assert (out / "keep.txt").read_text() == "precious"
    res = CliRunner().invoke(main, ["extract", str(d), "-o", str(tmp_path / "ds2"), "--strict", "--workers", "2"])
    assert res.exit_code != 0 and "skipped" in res.output


def test_dataset_show_and_missing_columns(tmp_path):
    d = _campaign(tmp_path)
    out = tmp_path / "ds"
    assert CliRunner().invoke(main, ["extract", str(d), "-o", str(out)]).exit_code == 0
    res = CliRunner().invoke(main, ["dataset", "show", str(out)])
    assert res.exit_code == 0 and "pdms-1-10" in res.output and "thrust_max_n" in res.output
    intact = (out / "histories.parquet").read_bytes()  # a table the summary does not read is verified too
    (out / "histories.parquet").write_bytes(intact[: len(intact) // 2])
    res = CliRunner().invoke(main, ["dataset", "show", str(out)])
    assert res.exit_code != 0 and "histories.parquet: changed" in res.output and "thrust_max_n" not in res.output
    (out / "histories.parquet").write_bytes(intact)
    gaits = pd.read_parquet(out / "gaits.parquet").drop(columns=["power_w"])
    gaits.to_parquet(out / "gaits.parquet")
    res = CliRunner().invoke(main, ["dataset", "show", str(out)])  # a table changed behind meta.json's back
    assert res.exit_code != 0 and "gaits.parquet: changed" in res.output and "Traceback" not in res.output
    meta = json.loads((out / "meta.json").read_text())
    meta["tables"]["gaits"] = sha256_of(out / "gaits.parquet")  # a table written so, checksum and all
    (out / "meta.json").write_text(json.dumps(meta))
    res = CliRunner().invoke(main, ["dataset", "show", str(out)])
    assert res.exit_code != 0 and "missing columns power_w" in res.output
    res = CliRunner().invoke(main, ["dataset", "show", str(tmp_path / "nothing")])
    assert res.exit_code != 0 and "not a dataset" in res.output


def test_extract_refuses_bins_below_one(tmp_path):
    d = _campaign(tmp_path)
    for bins in ("0", "-3"):
        out = tmp_path / f"ds{bins}"
        res = CliRunner().invoke(main, ["extract", str(d), "-o", str(out), "--bins", bins, "--workers", "1"])
        assert one_error(res) == f"Error: Invalid value for '--bins': {bins} is not in the range 1<=x<=20000."
        assert not out.exists()


def test_extract_refuses_more_bins_than_a_cycle_can_have_samples(tmp_path):
    d = _campaign(tmp_path)  # 1e8 bins per cycle: the process was killed for memory (exit 137), no message
    out = tmp_path / "ds"
    res = CliRunner().invoke(main, ["extract", str(d), "-o", str(out), "--bins", "20001", "--workers", "1"])
    assert one_error(res) == "Error: Invalid value for '--bins': 20001 is not in the range 1<=x<=20000."
    assert not out.exists()


def test_extract_refuses_negative_workers(tmp_path):
    d = _campaign(tmp_path)  # was ProcessPoolExecutor's traceback (max_workers must be greater than 0)
    out = tmp_path / "ds"
    res = CliRunner().invoke(main, ["extract", str(d), "-o", str(out), "--workers", "-3"])
    assert one_error(res) == "Error: Invalid value for '--workers': -3 is not in the range x>=0."
    assert not out.exists()


def test_extract_refuses_a_campaign_with_a_done_recording_missing(tmp_path):
    """A gait journaled done whose .mcap is gone is refused in one line (first file, count, fix), nothing written;
    failed and skipped gaits (no file) extract as before."""
    from bench import journal as jn

    d = write_campaign(tmp_path, (jn.GaitEntry(3, "g0003_f1.500_s50_p20_o22.5_fwd", "failed", reason="watchdog"),
                                  jn.GaitEntry(4, "g0004_f1.500_s60_p20_o22.5_fwd", "skipped",
                                               reason="unattainable")))
    ok = CliRunner().invoke(main, ["extract", str(d), "-o", str(tmp_path / "ds0"), "--workers", "1"])
    assert ok.exit_code == 0 and "3 gaits" in ok.output, ok.output  # failed/skipped gaits: nothing to miss
    files = sorted(d.glob("g*.mcap"))
    files[0].unlink()
    files[2].unlink()
    out = tmp_path / "ds"
    line = one_error(CliRunner().invoke(main, ["extract", str(d), "-o", str(out), "--workers", "1"]))
    assert f"{files[0]} and 1 more" in line and "2 recording(s) journaled done are missing" in line, line
    assert "restore them from a backup" in line, line
    assert not out.exists()
