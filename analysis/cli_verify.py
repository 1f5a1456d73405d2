"""`finbench verify DIR`: check a campaign directory, a dataset or a models folder against the checksums recorded in
it (journal sha256, meta.json table sha256, a model card's sha256 of its own content and of its weights) and every
recording's CRCs; exit 1 naming every changed file (docs/reliability.md, "Integrity")."""

from __future__ import annotations

import json
from pathlib import Path

import click

from bench import journal as jn

CARD_KIND = "finbench.forward_model"  #: analysis.models.artifacts.CARD_KIND (not imported: it loads torch)


def kind_of(directory: Path) -> str:
    """"campaign" (journal.jsonl), "dataset" (meta.json), "models" (model cards below it), "recordings" (only
    .mcap files) or "" when it is none of these."""
    if (directory / jn.JOURNAL_NAME).exists():
        return "campaign"
    if (directory / "meta.json").exists():
        return "dataset"
    if _cards(directory):
        return "models"
    if any(p for p in directory.glob("*.mcap") if not p.name.startswith(".")):
        return "recordings"
    return ""


def _cards(directory: Path) -> list[Path]:
    out = []
    for p in sorted(directory.glob("**/*.json")):
        if p.name.startswith("."):
            continue
        try:
            card = json.loads(p.read_bytes())
        except (OSError, ValueError):
            if p.with_suffix(".pt").exists():  # a damaged card beside its weights: checked (and named) as a card
                out.append(p)
            continue
        if isinstance(card, dict) and card.get("kind") == CARD_KIND:
            out.append(p)
    return out


def _recording_problems(paths: list[Path]) -> list[str]:
    from domain.recording.reader import RecordingError, read_recording

    problems = []
    for p in paths:
        try:
            read_recording(p, validate=True)
        except RecordingError as exc:
            problems.append(str(exc))
    return problems


def campaign_problems(directory: Path) -> tuple[list[str], int]:
    """(problems, files checked) of a campaign directory: done files against the journal, then every other
    finished .mcap by its CRCs."""
    from bench.integrity import campaign_problems as against_journal

    state = jn.read(directory)
    done = {e.file for e in state.gaits.values() if e.state == "done" and e.file}
    others = [p for p in sorted(directory.glob("*.mcap")) if not p.name.startswith(".") and p.name not in done]
    return against_journal(directory) + _recording_problems(others), len(done) + len(others)


#: what verify says of a card without `card_sha256` (format 1 or 2): it loads, but its content cannot be checked
UNCHECKED_CARD = "content not checksummed (written by an older finbench)"


def models_problems(directory: Path) -> tuple[list[str], int, list[str]]:
    """(problems, files checked, notes) of a models folder: each card readable, its content matching its
    `card_sha256` (read_card) and its weights matching their sha256; a note names each card of an older format
    whose content has no checksum to check."""
    from analysis.models.artifacts import ModelLoadError, content_checked, read_card
    from domain.checksum import changed

    problems, notes = [], []
    cards = _cards(directory)
    for p in cards:
        try:
            card = read_card(p)
        except ModelLoadError as exc:
            problems.append(str(exc))
            continue
        if not content_checked(card):
            notes.append(f"{p}: {UNCHECKED_CARD}; `finbench train ... --force` writes a checksummed card")
        weights = p.with_name(card["weights"]["file"])
        problem = changed(weights, card["weights"].get("sha256"))
        if problem is not None:
            problems.append(f"{weights}: {problem} against its card {p.name}; restore it or re-train")
    return problems, 2 * len(cards), notes


def problems_of(directory: Path) -> tuple[str, list[str], int, list[str]]:
    """(kind, problems, files checked, notes) of DIR; the notes name what could not be checked (a models folder's
    cards of an older format, without a checksum of their content)."""
    kind = kind_of(directory)
    notes: list[str] = []
    if kind == "campaign":
        problems, n = campaign_problems(directory)
    elif kind == "dataset":
        from analysis.dataset import verify_dataset

        problems = verify_dataset(directory)
        n = len(list(directory.glob("*.parquet"))) + 1
    elif kind == "models":
        problems, n, notes = models_problems(directory)
    elif kind == "recordings":
        paths = [p for p in sorted(directory.glob("*.mcap")) if not p.name.startswith(".")]
        problems, n = _recording_problems(paths), len(paths)
    else:
        raise click.ClickException(f"{directory}: not a campaign directory (journal.jsonl), a dataset (meta.json), "
                                   "a models folder (model cards) or a folder of recordings; nothing to verify")
    return kind, problems, n, notes


@click.command()
@click.argument("directories", nargs=-1, required=True,
                type=click.Path(exists=True, file_okay=False, path_type=Path))
def verify(directories: tuple[Path, ...]) -> None:
    """Check each campaign directory, dataset or models folder against the checksums recorded in it; exit 1 and
    name every file that changed. Model cards of an older format (no checksum of their content) are named as not
    checked; the folder is then not called intact, and the exit is 0 unless something changed."""
    total = 0
    for d in directories:
        try:
            kind, problems, n, notes = problems_of(d)
        except (jn.JournalError, ValueError) as exc:  # an unreadable journal or meta.json: one line
            raise click.ClickException(str(exc).splitlines()[0]) from None
        for line in problems:
            click.echo(f"changed: {line}", err=True)
        for line in notes:
            click.echo(f"not checked: {line}")
        total += len(problems)
        said = f"{len(problems)} changed" if problems or notes else "intact"
        if notes:  # not "intact": those cards' content was not checked
            said += f", {len(notes)} card(s) {UNCHECKED_CARD}"
        click.echo(f"{d}: {kind}, {n} files checked, {said}")
    if total:
        raise click.ClickException(f"{total} file(s) changed (listed above)")
