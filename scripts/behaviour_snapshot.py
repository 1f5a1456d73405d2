"""Behaviour snapshot for refactors: committed recordings -> datasets, a 16-gait sim:// campaign -> decoded samples.

    python scripts/behaviour_snapshot.py take DIR       # writes DIR/datasets/<material>-<campaign>/ and DIR/samples.npz
    python scripts/behaviour_snapshot.py compare A B    # table by table, sample by sample; exit 1 on any difference

Checked with tools finbench did not write: pandas reads the Parquet tables, the plain mcap reader with
mcap-protobuf-support decodes /fin/samples. Used for issue 15 (the domain layer) to show behaviour is unchanged.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

ROOT = Path(__file__).resolve().parent.parent
FINBENCH = [sys.executable, "-m", "bench"]
TABLES = ("gaits", "cycles", "histories")
#: columns that name the software or the source path, not behaviour
VOLATILE = ("source", "path", "software_version")

CAMPAIGN = textwrap.dedent("""\
    [campaign]
    id = "snapshot"
    material = "pdms-1-10"
    fin_id = "fin-01"
    operator = "snapshot"
    device = "sim://pdms-1-10?seed=1&speed=max"
    [sampling]
    sample_rate_hz = 500
    [gait]
    cycles = 4
    rest_s = 0.2
    settle_s = 0.1
    [tare]
    samples = 50
    [grid]
    stroke_amplitude_deg = [15, 40]
    pitch_amplitude_deg = [25, 38]
    frequency_hz = [1.0, 2.0]
    stroke_pitch_offset_deg = [-22.5]
    directions = ["forward", "backward"]
    """)


def take(out: Path) -> None:
    """Extract every committed recording campaign and run the 16-gait campaign into `out`."""
    out.mkdir(parents=True, exist_ok=False)
    for campaign in sorted(p for p in (ROOT / "recordings").glob("*/*") if (p / "journal.jsonl").exists()):
        name = f"{campaign.parent.name}-{campaign.name}"
        subprocess.run([*FINBENCH, "extract", str(campaign), "-o", str(out / "datasets" / name)], check=True,
                       capture_output=True)
    toml = out / "campaign.toml"
    toml.write_text(CAMPAIGN)
    subprocess.run([*FINBENCH, "run", str(toml), "--out", str(out / "run"), "--yes"], check=True,
                   capture_output=True, stdin=subprocess.DEVNULL)
    arrays = {}
    for path in sorted((out / "run").glob("*.mcap")):
        with open(path, "rb") as fh:
            blocks = [m for _, _, _, m in make_reader(fh, decoder_factories=[DecoderFactory()])
                      .iter_decoded_messages(topics=["/fin/samples"])]
        for field in ("stroke_pot", "pitch_pot", "load_x", "load_y", "load_z", "stroke_current", "pitch_current",
                      "supply", "cmd_stroke", "cmd_pitch", "cycle"):
            arrays[f"{path.stem}/{field}"] = np.concatenate([np.asarray(getattr(b, field)) for b in blocks])
        arrays[f"{path.stem}/first_index"] = np.array([b.first_index for b in blocks])
    np.savez_compressed(out / "samples.npz", **arrays)
    print(f"snapshot in {out}: {len(list((out / 'datasets').iterdir()))} datasets, "
          f"{len(list((out / 'run').glob('*.mcap')))} gait recordings")


def compare(a: Path, b: Path) -> int:
    """Print one line per table and one for the samples; return the number of differences."""
    bad = 0
    for ds in sorted((a / "datasets").iterdir()):
        for table in TABLES:
            ta = pd.read_parquet(ds / f"{table}.parquet")
            tb = pd.read_parquet(b / "datasets" / ds.name / f"{table}.parquet")
            drop = [c for c in ta.columns if c in VOLATILE]
            added = [c for c in tb.columns if c not in ta.columns]  # new columns: reported, the old compared
            try:
                pd.testing.assert_frame_equal(ta.drop(columns=drop), tb[list(ta.columns)].drop(columns=drop),
                                              check_exact=True)
                extra = f"; new columns: {', '.join(added)}" if added else ""
                print(f"same      {ds.name}/{table}.parquet ({len(ta)} rows x {ta.shape[1]} columns{extra})")
            except AssertionError as exc:
                bad += 1
                print(f"DIFFERENT {ds.name}/{table}.parquet: {str(exc).splitlines()[0]}")
    sa, sb = np.load(a / "samples.npz"), np.load(b / "samples.npz")
    keys = sorted(sa.files)
    differing = [k for k in keys if k not in sb.files or not np.array_equal(sa[k], sb[k])]
    missing = sorted(set(sb.files) - set(keys))
    n = sum(sa[k].size for k in keys if k.endswith("/cycle"))
    if differing or missing:
        bad += 1
        print(f"DIFFERENT samples: {len(differing)} arrays differ, {len(missing)} extra ({(differing + missing)[:3]})")
    else:
        print(f"same      16-gait campaign: {len(keys) // 12} gaits, {n} samples x 11 fields, identical")
    return bad


def main(argv: list[str]) -> int:
    if len(argv) == 2 and argv[0] == "take":
        take(Path(argv[1]))
        return 0
    if len(argv) == 3 and argv[0] == "compare":
        return 1 if compare(Path(argv[1]), Path(argv[2])) else 0
    print(__doc__)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
