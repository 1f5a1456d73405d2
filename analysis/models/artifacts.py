"""Model files: weights (torch state_dict, loaded with weights_only=True, never pickled code) plus a checked JSON card.

Layout: MODELS/<material>/<name>.pt and MODELS/<material>/<name>.json, the name being the family (`dnn`) or, for an
ensemble, `<family>-ens<N>` (`dnn-ens5`: analysis.models.ensemble). Card format 2 adds `name`, `ensemble`,
`validity` and `calibration`; format 1 cards (without them) still load: validity unknown, no intervals. Format 3
adds `card_sha256`, the SHA-256 of the card's own content, checked on every read; cards of formats 1 and 2 (written
before it) still load without that check.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

from analysis.models.base import TARGETS, ForwardNet
from analysis.models.ensemble import ENSEMBLE_TAG, Ensemble, ensemble_name, parse_name
from analysis.models.families import build, family_names
from domain.checksum import changed, json_sha256, sha256_of
from domain.gait import GAIT_COLUMNS

if TYPE_CHECKING:  # not at run time: loading a model for prediction never imports the dataset reader
    from analysis.models.data import MaterialData

FORMAT_VERSION = 3
#: card versions this finbench reads: 1 (before validity and calibration) loads with validity 'unknown' and no
#: prediction intervals (analysis.models.validity, analysis.models.predict); 1 and 2 (before `card_sha256`) load
#: without the check of the card's own content
READS_VERSIONS = (1, 2, 3)
#: the card's key holding the SHA-256 of its own content (domain.checksum.json_sha256 of the card without this key)
CARD_CHECKSUM_KEY = "card_sha256"
#: the first card format that always carries CARD_CHECKSUM_KEY (a format-3 card without one has been edited)
CHECKSUMMED_SINCE = 3
CARD_KIND = "finbench.forward_model"
INPUT_SCHEMA: dict[str, Any] = {
    "version": 1,
    "columns": list(GAIT_COLUMNS),
    "units": ["Hz", "deg", "deg", "deg", "0 forward / 1 backward"],
    "values": "commanded",
    "outputs": list(TARGETS),
}


class ModelLoadError(ValueError):
    """A model that must not be used; the message names the file, the problem and the fix."""


def software_version() -> str:
    """The installed finbench version."""
    try:
        return importlib.metadata.version("finbench")
    except importlib.metadata.PackageNotFoundError:
        from bench import __version__

        return __version__


def model_paths(models_dir: Path | str, material: str, family: str) -> tuple[Path, Path]:
    """(weights, card) paths of one model under MODELS; `family` is a model name ('dnn', 'dnn-ens5')."""
    base = Path(models_dir) / material / family
    return base.with_suffix(".pt"), base.with_suffix(".json")


def model_name(card: dict[str, Any]) -> str:
    """The card's model name: its family, or '<family>-ens<N>' for an ensemble (format 1 cards: the family)."""
    return str(card.get("name") or ensemble_name(card["family"], (card.get("ensemble") or {}).get("members")))


def _sort_key(p: Path) -> tuple[str, int, int] | None:
    family, members = parse_name(p.stem)
    names = family_names()
    if family not in names or members == 0:
        return None
    return p.parent.name, names.index(family), members or 0


def find_cards(models_dir: Path | str) -> list[Path]:
    """Every model card under MODELS of a registered family (single models and ensembles), sorted by material, the
    registry's family order, then single model before ensembles (by member count)."""
    keyed = [(k, p) for p in Path(models_dir).glob("*/*.json") if (k := _sort_key(p)) is not None]
    return [p for _, p in sorted(keyed)]


def resolve_name(models_dir: Path | str, material: str, name: str) -> str:
    """The model name to load for `name` under MODELS/<material>: 'dnn-ens5' as is; 'dnn-ens' the dnn ensemble
    with the most members; 'dnn' the single model when there is one, else the dnn ensemble with the most members
    (docs/models.md, "Ensembles"). An unknown family is UnknownFamilyError; nothing found returns `name` (the
    loader then says "card not found")."""
    from analysis.models.families import get_family

    family, members = parse_name(name)
    get_family(family)
    if members:
        return name
    folder = Path(models_dir) / material
    if members is None and (folder / f"{name}.json").exists():
        return name
    ens = []
    for p in folder.glob(f"{family}{ENSEMBLE_TAG}*.json"):
        base, n = parse_name(p.stem)
        if base == family and n:
            ens.append((n, p.stem))
    return max(ens)[1] if ens else name


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.partial")  # unique per process
    with tmp.open("wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _name(model: ForwardNet | Ensemble) -> str:
    return ensemble_name(model.family, len(model) if isinstance(model, Ensemble) else None)


def make_card(model: ForwardNet | Ensemble, data: MaterialData, report: dict[str, Any], weights_name: str,
              weights_sha256: str) -> dict[str, Any]:
    """The JSON card of a trained model (a single model or an ensemble)."""
    return {
        "kind": CARD_KIND,
        "format_version": FORMAT_VERSION,
        "name": _name(model),
        "family": model.family,
        "ensemble": report.get("ensemble"),
        "material": data.material,
        "input_schema": INPUT_SCHEMA,
        "architecture": model.architecture(),
        "normalisation": model.normalisation(),
        "dataset": {
            "path": str(data.root),
            "checksum_sha256": data.checksum,
            "format_version": data.meta.get("format_version"),
            "gaits": len(data.gaits),
            "directions": sorted(int(d) for d in data.gaits.direction.unique()),
        },
        "split": report["split"],
        "training": {**report["settings"], "device": report["device"], **report["fit"]},
        "metrics": report["metrics"],
        "validity": report.get("validity"),
        "calibration": report.get("calibration"),
        "software_version": software_version(),
        "torch_version": torch.__version__,
        "weights": {"file": weights_name, "sha256": weights_sha256},
    }


def seal_card(card: dict[str, Any]) -> dict[str, Any]:
    """The card as it is written: its parsed-then-dumped JSON form (so floats, tuples and keys are what a reader
    parses back) with `card_sha256` over that content. A `_path` (read_card's note of where a card was read) and an
    earlier `card_sha256` are dropped, so a card read, changed and written again carries its new content's digest."""
    body = json.loads(json.dumps({k: v for k, v in card.items() if k not in (CARD_CHECKSUM_KEY, "_path")}))
    return {**body, CARD_CHECKSUM_KEY: json_sha256(body)}


def write_card(card_path: Path | str, card: dict[str, Any]) -> Path:
    """Write `card` at `card_path` atomically, sealed with the checksum of its content (seal_card): the one way a
    card is written or rewritten in place. Returns the path."""
    card_path = Path(card_path)
    _atomic_write(card_path, (json.dumps(seal_card(card), indent=2) + "\n").encode())
    return card_path


def content_checked(card: dict[str, Any]) -> bool:
    """Whether the card's content is covered by its `card_sha256` (checked by read_card); False for a card of format
    1 or 2, written by an older finbench without one."""
    return CARD_CHECKSUM_KEY in card


def _retrain(card: dict[str, Any]) -> str:
    """The `finbench train` command that writes this card's model again."""
    family = card.get("family") if card.get("family") in family_names() else "FAMILY"
    members = (card.get("ensemble") or {}).get("members") if isinstance(card.get("ensemble"), dict) else None
    return f"finbench train DATASET -f {family}{f' --ensemble {members}' if members else ''} -o MODELS --force"


def _content_problem(card: dict[str, Any]) -> str | None:
    """What is wrong with the card's content against its `card_sha256`, or None when it matches (or the card is of a
    format before the checksum and has none)."""
    if CARD_CHECKSUM_KEY not in card:
        if card.get("format_version") in READS_VERSIONS and card["format_version"] < CHECKSUMMED_SINCE:
            return None
        return f"no `{CARD_CHECKSUM_KEY}`, which format {card.get('format_version')} cards carry"
    expected = card[CARD_CHECKSUM_KEY]
    if not isinstance(expected, str) or len(expected) != 64:
        return f"`{CARD_CHECKSUM_KEY}` {expected!r:.20} is not a SHA-256"
    digest = json_sha256({k: v for k, v in card.items() if k != CARD_CHECKSUM_KEY})
    return None if digest == expected else f"sha256 {digest[:12]}, recorded {expected[:12]}"


def save_model(model: ForwardNet | Ensemble, data: MaterialData, report: dict[str, Any], models_dir: Path | str,
               overwrite: bool = False) -> Path:
    """Write the weights and the card (atomically, weights first); returns the card path."""
    weights, card_path = model_paths(models_dir, data.material, _name(model))
    if not overwrite and (weights.exists() or card_path.exists()):
        raise FileExistsError(f"{card_path}: a model is already there; pass --force to replace it")
    weights.parent.mkdir(parents=True, exist_ok=True)
    tmp = weights.with_name(f".{weights.name}.{os.getpid()}.partial")  # unique per process
    torch.save({k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}, tmp)
    digest = sha256_of(tmp)
    os.replace(tmp, weights)
    return write_card(card_path, make_card(model, data, report, weights.name, digest))


def read_card(path: Path | str) -> dict[str, Any]:
    """The card at `path` (a .json card or its .pt weights), checked for kind, format version, its content against
    its `card_sha256` (format 3; older cards have none), family, weights name and the shape of its sections."""
    path = Path(path)
    card_path = path.with_suffix(".json") if path.suffix == ".pt" else path
    fix = "re-train it with `finbench train`"
    try:
        card = json.loads(card_path.read_text())
    except FileNotFoundError:
        raise ModelLoadError(f"{card_path}: model card not found; {fix}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ModelLoadError(f"{card_path}: not a model card ({exc}); {fix}") from None
    if not isinstance(card, dict) or card.get("kind") != CARD_KIND:
        raise ModelLoadError(f"{card_path}: not a finbench forward-model card; {fix}")
    if card.get("format_version") not in READS_VERSIONS:
        raise ModelLoadError(f"{card_path}: model format version {card.get('format_version')!r}, this finbench "
                             f"({software_version()}) reads versions {', '.join(map(str, READS_VERSIONS))}; {fix}")
    problem = _content_problem(card)
    if problem is not None:
        raise ModelLoadError(f"{card_path}: model card content changed since it was written ({problem}); retrain it "
                             f"({_retrain(card)}) or restore the card from a backup")
    if card.get("family") not in family_names():
        raise ModelLoadError(f"{card_path}: unknown family {card.get('family')!r} (this finbench knows "
                             f"{', '.join(family_names())}); {fix}")
    weights = card.get("weights")
    name = weights.get("file") if isinstance(weights, dict) else None
    if not isinstance(name, str) or not name or Path(name).name != name or name in (".", ".."):
        raise ModelLoadError(f"{card_path}: its `weights` must name a file beside the card (got {weights!r}); {fix}")
    damage = card_damage(card)
    if damage:
        raise ModelLoadError(f"{card_path}: model card is damaged: {damage}; retrain it ({_retrain(card)})")
    card["_path"] = str(card_path)
    return card


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _b64_floats(v: Any, width: int) -> bool:
    """`v` is base64 of float32 values, a whole number of rows of `width` (the card's compact number lists)."""
    import base64
    import binascii

    if not isinstance(v, str):
        return False
    try:
        n = len(base64.b64decode(v, validate=True))
    except (binascii.Error, ValueError):
        return False
    return n % (4 * width) == 0


def _validity_damage(v: Any) -> str:
    from analysis.models.validity import CONTINUOUS

    if not isinstance(v, dict):
        return f"`validity` is not a section (got {v!r:.40})"
    dirs = v.get("directions")
    if not isinstance(dirs, list) or not dirs or any(d not in (0, 1) or isinstance(d, bool) for d in dirs):
        return f"`validity.directions` must list the trained directions 0 and/or 1 (got {dirs!r:.40})"
    if not _number(v.get("threshold")) or not v["threshold"] >= 0:
        return f"`validity.threshold` must be a number >= 0 (got {v.get('threshold')!r:.40})"
    per = v.get("per_direction")
    if not isinstance(per, dict):
        return "`validity.per_direction` is missing"
    for d in dirs:
        p = per.get(str(d))
        if not isinstance(p, dict):
            return f"`validity.per_direction.{d}` is missing"
        ranges = p.get("ranges")
        if not isinstance(ranges, dict) or any(
                not isinstance(ranges.get(c), list) or len(ranges[c]) != 2 or not all(map(_number, ranges[c]))
                for c in CONTINUOUS):
            return f"`validity.per_direction.{d}.ranges` must give [min, max] of {', '.join(CONTINUOUS)}"
        if not _b64_floats(p.get("points_f32_b64"), len(CONTINUOUS)) or not p["points_f32_b64"]:
            return f"`validity.per_direction.{d}.points_f32_b64` is not the training gaits' base64 float32 points"
    return ""


def _calibration_damage(c: Any) -> str:
    if c is None:  # trained with --calibration none
        return ""
    if not isinstance(c, dict):
        return f"`calibration` is not a section (got {c!r:.40})"
    method = c.get("method")
    if method == "none":  # too few calibration gaits: the reason is recorded
        return "" if isinstance(c.get("reason"), str) else "`calibration.reason` is missing"
    if method not in ("absolute", "normalised"):
        return f"`calibration.method` {method!r:.40} is none of absolute, normalised, none"
    if not isinstance(c.get("gaits"), int) or isinstance(c.get("gaits"), bool):
        return "`calibration.gaits` must be a count"
    targets = c.get("targets")
    if not isinstance(targets, dict):
        return "`calibration.targets` is missing"
    for name in TARGETS:
        t = targets.get(name)
        if not isinstance(t, dict):
            return f"`calibration.targets.{name}` is missing"
        if not isinstance(t.get("q"), dict) or not _number(t["q"].get("0.9")):
            return f"`calibration.targets.{name}.q` must hold the 90 % quantile (\"0.9\": a number)"
        if not _number(t.get("beta")):
            return f"`calibration.targets.{name}.beta` must be a number"
        if not _b64_floats(t.get("scores_f32_b64"), 1):
            return f"`calibration.targets.{name}.scores_f32_b64` is not base64 float32 scores"
    return ""


def card_damage(card: dict[str, Any]) -> str:
    """'' when the card's `validity` and `calibration` sections have the shape this finbench writes; else what is
    wrong, for "model card is damaged: <what>". Format 1 cards predate both sections and are not checked (they load
    with validity unknown and no intervals)."""
    if card.get("format_version") == 1:
        return ""
    for key in ("validity", "calibration"):
        if key not in card:
            return f"no `{key}` section (format {card.get('format_version')} cards have one)"
    return _validity_damage(card["validity"]) or _calibration_damage(card["calibration"])


def load_model(path: Path | str, material: str | None = None) -> tuple[ForwardNet | Ensemble, dict[str, Any]]:
    """Load a model (eval mode, CPU) after checking its card: material (if given), input schema, weights checksum.
    An ensemble card (`ensemble.members`) rebuilds that many members of its family."""
    card = read_card(path)
    card_path = Path(card["_path"])
    if material is not None and card.get("material") != material:
        raise ModelLoadError(f"{card_path}: model trained for material {card.get('material')!r}, not {material!r}; "
                             f"use the model under MODELS/{material}/ or train one for {material!r}")
    if card.get("input_schema") != INPUT_SCHEMA:
        raise ModelLoadError(f"{card_path}: input schema {card.get('input_schema')} differs from this finbench's "
                             f"{INPUT_SCHEMA}; re-train it with `finbench train`")
    weights = card_path.with_name(card["weights"]["file"])  # a plain name beside the card (read_card checks it)
    if not weights.is_file():
        raise ModelLoadError(f"{weights}: weights file missing; restore it or re-train with `finbench train`")
    problem = changed(weights, card["weights"].get("sha256"))  # the one checksum helper (domain.checksum)
    if problem is not None:
        raise ModelLoadError(f"{weights}: weights corrupted (SHA-256 differs from its card {card_path.name}: "
                             f"{problem}); restore the file or re-train with `finbench train`")
    try:
        state = torch.load(weights, map_location="cpu", weights_only=True)
        members = int((card.get("ensemble") or {}).get("members") or 0)
        if members:
            model: ForwardNet | Ensemble = Ensemble([build(card["family"], **card.get("architecture", {}))
                                                     for _ in range(members)])
        else:
            model = build(card["family"], **card.get("architecture", {}))
        model.load_state_dict(state, strict=True)
    except Exception as exc:  # any unreadable or mismatched weights is one clear error
        raise ModelLoadError(f"{weights}: weights do not load into a {card['family']} model ({exc}); "
                             f"re-train with `finbench train`") from None
    return model.eval(), card
