"""A model card carries the SHA-256 of its own content: an edited card is refused on every read and by verify, a card
written by an older finbench (no checksum) still loads and verify says it was not checked (small closed-form models)."""

from __future__ import annotations

import itertools
import json
import math
import shutil
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
from click.testing import CliRunner

from analysis.models.artifacts import (
    CARD_CHECKSUM_KEY,
    FORMAT_VERSION,
    ModelLoadError,
    load_model,
    read_card,
    seal_card,
    write_card,
)
from bench.cli import main
from domain.checksum import json_sha256
from domain.gait import GAIT_COLUMNS
from tests.analysis.synthetic_dataset import write_synthetic_dataset
from tests.cli_refusal import one_error

MATERIAL = "pdms-1-10"
GRID = {"frequency_hz": (1.0, 1.5, 2.0), "stroke_amplitude_deg": (15.0, 32.5, 55.0),
        "pitch_amplitude_deg": (0.0, 15.0, 32.0, 55.0), "stroke_pitch_offset_deg": (-22.5, 0.0, 45.0),
        "direction": (0,)}
CHANGED = "model card content changed since it was written"
FIX = "or restore the card from a backup"


def run(*args: Any) -> Any:
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A 60-gait forward-only dataset and linear + quartic models trained on it by the CLI (closed form: fast),
    with intervals calibrated on a random 40 % of the non-holdout gaits."""
    root = tmp_path_factory.mktemp("card_checksum")
    rows = list(itertools.product(*(GRID[c] for c in GAIT_COLUMNS)))[:60]
    g = pd.DataFrame(rows, columns=list(GAIT_COLUMNS)).astype({"direction": "int8"})
    ds = write_synthetic_dataset(root / "ds", material=MATERIAL, seed=1, directions=(0,), bins=8, gaits=g)
    res = run("train", ds, "-f", "linear,quartic", "--calibration", "random", "--calibration-fraction", "0.4",
              "-o", root / "models", "-q")
    assert res.exit_code == 0, res.output
    return {"ds": ds, "models": root / "models"}


def _copy(small: dict[str, Path], tmp_path: Path) -> tuple[Path, Path]:
    """A fresh copy of the small MODELS folder; (folder, its linear card)."""
    models = tmp_path / "m"
    shutil.copytree(small["models"], models)
    return models, models / MATERIAL / "linear.json"


def _verify(models: Path) -> Any:
    return run("verify", models)


def test_a_written_card_carries_the_checksum_of_its_content_and_loads(small):
    card = small["models"] / MATERIAL / "linear.json"
    d = json.loads(card.read_text())
    assert d["format_version"] == FORMAT_VERSION == 3
    assert d[CARD_CHECKSUM_KEY] == json_sha256({k: v for k, v in d.items() if k != CARD_CHECKSUM_KEY})
    _, loaded = load_model(card, MATERIAL)
    assert loaded[CARD_CHECKSUM_KEY] == d[CARD_CHECKSUM_KEY]
    res = _verify(small["models"])
    assert res.exit_code == 0 and "4 files checked, intact" in res.output and "not checked" not in res.output


def _quantile(d: dict) -> None:
    d["calibration"]["targets"]["thrust_n"]["q"]["0.9"] *= 0.5  # narrower intervals than calibrated


def _validity_box(d: dict) -> None:
    d["validity"]["per_direction"]["0"]["ranges"]["frequency_hz"][1] = 3.0  # a wider trusted domain


def _metadata(d: dict) -> None:
    d["software_version"] = "9.9.9"


def _checksum_removed(d: dict) -> None:
    del d[CARD_CHECKSUM_KEY]  # a format-3 card always has one


def _key_added(d: dict) -> None:
    d["note"] = "tuned by hand"


EDITS = {"calibration quantile": _quantile, "validity box": _validity_box, "metadata": _metadata,
         "checksum removed": _checksum_removed, "key added": _key_added}


@pytest.mark.parametrize("how", list(EDITS))
def test_an_edited_card_is_refused_on_load_and_by_verify_in_one_line(small, tmp_path, how):
    models, card = _copy(small, tmp_path)
    d = json.loads(card.read_text())
    EDITS[how](d)
    card.write_text(json.dumps(d, indent=2))
    with pytest.raises(ModelLoadError) as exc:
        load_model(card)
    msg = str(exc.value)
    assert msg.startswith(f"{card}: {CHANGED} (") and "\n" not in msg
    assert "retrain it (finbench train DATASET -f linear -o MODELS --force) " + FIX in msg
    with pytest.raises(ModelLoadError, match=CHANGED):
        read_card(card)
    line = one_error(run("interpolate", models, "-f", "linear", "-o", tmp_path / "g.parquet"))
    assert f"{card}: {CHANGED}" in line and FIX in line
    assert not (tmp_path / "g.parquet").exists()
    res = _verify(models)
    assert res.exit_code == 1 and "Traceback" not in res.output
    named = [ln for ln in res.output.splitlines() if ln.startswith("changed:")]
    assert named == [f"changed: {msg}"], res.output
    assert "1 changed" in res.output and "intact" not in res.output


def test_a_checksum_that_is_not_a_sha256_is_refused(small, tmp_path):
    _, card = _copy(small, tmp_path)
    d = json.loads(card.read_text())
    d[CARD_CHECKSUM_KEY] = "yes"
    card.write_text(json.dumps(d))
    with pytest.raises(ModelLoadError, match=f"{CHANGED} \\(`card_sha256` 'yes' is not a SHA-256\\)"):
        load_model(card)


def test_reformatting_a_card_is_not_a_change(small, tmp_path):
    """The checksum is over the parsed content: indentation, key order and number spelling do not matter."""
    _, card = _copy(small, tmp_path)
    d = json.loads(card.read_text())
    text = json.dumps(dict(reversed(list(d.items()))), indent=None, separators=(", ", ": "))
    q = repr(d["calibration"]["targets"]["thrust_n"]["q"]["0.9"])
    assert q in text
    card.write_text(text.replace(q, f"{float(q):.17e}"))  # the same float, spelled with an exponent
    load_model(card)


def test_an_older_card_without_the_checksum_loads_and_verify_says_it_was_not_checked(small, tmp_path):
    models, card = _copy(small, tmp_path)
    d = json.loads(card.read_text())
    del d[CARD_CHECKSUM_KEY]
    d["format_version"] = 2  # what finbench wrote before the card checksum
    card.write_text(json.dumps(d, indent=2))
    _, loaded = load_model(card, MATERIAL)
    assert CARD_CHECKSUM_KEY not in loaded
    res = _verify(models)
    assert res.exit_code == 0, res.output
    notes = [ln for ln in res.output.splitlines() if ln.startswith("not checked:")]
    assert notes == [f"not checked: {card}: content not checksummed (written by an older finbench); "
                     "`finbench train ... --force` writes a checksummed card"], res.output
    assert "intact" not in res.output
    assert "0 changed, 1 card(s) content not checksummed (written by an older finbench)" in res.output


def test_a_card_read_changed_and_written_again_is_sealed_anew(small, tmp_path):
    """write_card (the one card writer) seals the parsed form: awkward floats, tuples and the reader's `_path`."""
    models, card = _copy(small, tmp_path)
    d = read_card(card)
    d["metrics"]["extra"] = {"sum": 0.1 + 0.2, "tiny": 5e-324, "big": 1.7976931348623157e308, "inf": math.inf,
                             "pair": (1, 2.5), "neg": -0.0}
    write_card(card, d)
    written = json.loads(card.read_text())
    assert "_path" not in written and written[CARD_CHECKSUM_KEY] != d[CARD_CHECKSUM_KEY]
    _, loaded = load_model(card)
    assert loaded["metrics"]["extra"]["sum"] == 0.1 + 0.2 and loaded["metrics"]["extra"]["inf"] == math.inf
    assert seal_card(loaded) == written
    assert _verify(models).output.rstrip().endswith("intact")


def test_every_command_that_writes_into_models_leaves_valid_cards(small, tmp_path):
    """train --force rewrites cards in place; evaluate (--force, into MODELS by default) and interpolate write beside
    or from them: afterwards every card still matches its checksum and loads."""
    models, card = _copy(small, tmp_path)
    before = json.loads(card.read_text())[CARD_CHECKSUM_KEY]
    res = run("train", small["ds"], "-f", "linear", "--calibration", "random", "--calibration-fraction", "0.4",
              "-o", models, "--force", "-q")
    assert res.exit_code == 0, res.output
    for _ in range(2):
        res = run("evaluate", models, small["ds"], "--force")
        assert res.exit_code == 0, res.output
    res = run("interpolate", models, "-f", "quartic", "-o", tmp_path / "g.parquet")
    assert res.exit_code == 0, res.output
    for name in ("linear", "quartic"):
        d = json.loads((models / MATERIAL / f"{name}.json").read_text())
        assert d[CARD_CHECKSUM_KEY] == json_sha256({k: v for k, v in d.items() if k != CARD_CHECKSUM_KEY})
        load_model(models / MATERIAL / f"{name}.json", MATERIAL)
    assert json.loads(card.read_text())[CARD_CHECKSUM_KEY] == before  # the same seed: the same content
    res = _verify(models)
    assert res.exit_code == 0 and res.output.rstrip().endswith("intact"), res.output
