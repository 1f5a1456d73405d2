"""What an evaluation was computed from: the dataset's checksum and every model card's and weights' sha256, kept
beside MODELS/evaluation.csv (evaluation.inputs.json) by `finbench evaluate`; the report reuses the CSV only when
they still match (a model retrained since, or another dataset, means the report evaluates afresh)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from domain.checksum import sha256_of

INPUTS_NAME = "evaluation.inputs.json"


def fingerprint(models: Path | str, dataset: Path | str, families: tuple[str, ...] | None = None) -> dict[str, Any]:
    """The inputs of an evaluation of every card under MODELS (or only `families`) on DATASET."""
    from analysis.dataset import dataset_checksum
    from analysis.models.artifacts import find_cards

    cards: dict[str, list[str]] = {}
    for card in find_cards(models):
        try:
            weights = json.loads(card.read_text(encoding="utf-8")).get("weights", {}).get("file", "")
            wsha = sha256_of(card.with_name(weights)) if weights else ""
        except (OSError, ValueError, AttributeError):
            wsha = ""
        cards[str(card.relative_to(models))] = [sha256_of(card), wsha]
    return {"dataset_checksum": dataset_checksum(dataset), "families": sorted(families) if families else None,
            "cards": cards}


def write(out_dir: Path, inputs: dict[str, Any]) -> Path:
    """Keep the inputs beside the evaluation's CSV."""
    path = Path(out_dir) / INPUTS_NAME
    path.write_text(json.dumps(inputs, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    return path


def stale_reason(models: Path | str, dataset: Path | str) -> str | None:
    """None when MODELS/evaluation.csv was computed from exactly the current cards, weights and dataset; else why
    not (the report then evaluates afresh)."""
    path = Path(models) / INPUTS_NAME
    try:
        kept = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return f"no {INPUTS_NAME} beside it (written by an older `finbench evaluate`)"
    if not isinstance(kept, dict):
        return f"{INPUTS_NAME} is damaged"
    now = fingerprint(models, dataset)
    if kept.get("families"):
        return f"it covers only {', '.join(kept['families'])}"
    if kept.get("dataset_checksum") != now["dataset_checksum"]:
        return "it was computed on another dataset (checksum differs)"
    if kept.get("cards") != now["cards"]:
        changed = sorted(set(kept.get("cards") or {}) ^ set(now["cards"]) | {
            k for k in now["cards"] if (kept.get("cards") or {}).get(k) not in (None, now["cards"][k])})
        return f"models changed since ({', '.join(changed[:4])})"
    return None
