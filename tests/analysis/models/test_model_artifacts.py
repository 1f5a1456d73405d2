"""Model files round-trip exactly; a wrong material, schema or version, or damaged weights, is refused clearly."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from analysis.models import FAMILIES
from analysis.models.artifacts import (
    FORMAT_VERSION,
    ModelLoadError,
    find_cards,
    load_model,
    model_paths,
    save_model,
    seal_card,
)


def _copy_model(trained, family: str, dst: Path) -> Path:
    """Copy one trained model (weights + card) to a fresh MODELS dir; returns the card path."""
    src = trained["cards"][family]
    (dst / src.parent.name).mkdir(parents=True)
    for p in (src, src.with_suffix(".pt")):
        shutil.copy(p, dst / src.parent.name / p.name)
    return dst / src.parent.name / src.name


@pytest.mark.parametrize("family", FAMILIES)
def test_round_trip_predicts_the_same(trained, data, family):
    net, card = load_model(trained["cards"][family], "pdms-1-10")
    x = torch.as_tensor(data.x[:100], dtype=torch.float32)
    with torch.inference_mode():
        assert torch.equal(net(x), trained["models"][family](x))
    assert card["family"] == family and card["material"] == "pdms-1-10"
    assert card["format_version"] == FORMAT_VERSION
    assert card["dataset"]["checksum_sha256"] == data.checksum and card["dataset"]["directions"] == [0, 1]
    assert card["input_schema"]["columns"][-1] == "direction"
    assert set(card["normalisation"]) == {"x_mean", "x_std", "y_mean", "y_std"}
    assert card["metrics"]["holdout"]["n"] == 978 and card["software_version"]


def test_find_cards_lists_every_family_in_paper_order(trained):
    assert [p.stem for p in find_cards(trained["dir"])] == list(FAMILIES)


def test_wrong_material_is_refused(trained):
    with pytest.raises(ModelLoadError, match=r"dnn\.json: model trained for material 'pdms-1-10', not 'rigid'"):
        load_model(trained["cards"]["dnn"], "rigid")


def test_wrong_format_version_is_refused(trained, tmp_path):
    card = _copy_model(trained, "linear", tmp_path)
    d = json.loads(card.read_text())
    d["format_version"] = FORMAT_VERSION + 1
    card.write_text(json.dumps(d))
    with pytest.raises(ModelLoadError, match=f"{card}: model format version {FORMAT_VERSION + 1}"):
        load_model(card)


def test_wrong_input_schema_is_refused(trained, tmp_path):
    card = _copy_model(trained, "dnn", tmp_path)
    d = json.loads(card.read_text())
    d["input_schema"]["columns"] = d["input_schema"]["columns"][:4]  # a model without direction
    card.write_text(json.dumps(seal_card(d)))  # as if written so (an edited card is refused before: test_card_checksum)
    with pytest.raises(ModelLoadError, match="input schema .* differs"):
        load_model(card)


def test_corrupted_weights_are_refused(trained, tmp_path):
    card = _copy_model(trained, "lstm", tmp_path)
    w = card.with_suffix(".pt")
    raw = bytearray(w.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    w.write_bytes(bytes(raw))
    with pytest.raises(ModelLoadError, match=r"lstm\.pt: weights corrupted \(SHA-256"):
        load_model(card)


def test_truncated_card_and_missing_weights(trained, tmp_path):
    card = _copy_model(trained, "mlp", tmp_path)
    card.with_suffix(".pt").unlink()
    with pytest.raises(ModelLoadError, match=r"mlp\.pt: weights file missing"):
        load_model(card)
    card.write_text(card.read_text()[:50])
    with pytest.raises(ModelLoadError, match="not a model card"):
        load_model(card)


class _Payload:
    """A pickle that would run code on load (it must never run)."""

    def __reduce__(self):
        return (Path.write_text, (Path("/tmp/finbench_pickle_ran"), "ran"))


def test_weights_that_carry_code_are_refused_without_running_it(trained, tmp_path):
    marker = Path("/tmp/finbench_pickle_ran")
    marker.unlink(missing_ok=True)
    card = _copy_model(trained, "dnn", tmp_path)
    w = card.with_suffix(".pt")
    torch.save({"payload": _Payload()}, w)
    d = json.loads(card.read_text())
    import hashlib

    d["weights"]["sha256"] = hashlib.sha256(w.read_bytes()).hexdigest()  # even with a matching checksum
    card.write_text(json.dumps(seal_card(d)))  # and a card that matches its own
    with pytest.raises(ModelLoadError, match="weights do not load"):
        load_model(card)
    assert not marker.exists()


def test_save_refuses_to_overwrite(trained, data, tmp_path):
    model = trained["models"]["linear"]
    report = trained["reports"]["linear"]
    card = save_model(model, data, report, tmp_path)
    before = card.read_bytes()
    with pytest.raises(FileExistsError, match="pass --force"):
        save_model(model, data, report, tmp_path)
    assert card.read_bytes() == before
    save_model(model, data, report, tmp_path, overwrite=True)
    weights, card2 = model_paths(tmp_path, "pdms-1-10", "linear")
    assert weights.exists() and card2 == card
    assert not list(tmp_path.rglob("*.partial"))
    assert np.isfinite(json.loads(card.read_text())["metrics"]["test"]["thrust_mae_n"])
