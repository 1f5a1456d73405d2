"""`finbench campaign init|check`: write the commented default campaign file, or validate one."""

from __future__ import annotations

import os
from collections import Counter
from importlib import resources
from pathlib import Path

import click

from bench import campaign as cp


def template_text() -> str:
    """The commented default campaign file shipped with the package."""
    return resources.files("bench").joinpath("campaign_template.toml").read_text(encoding="utf-8")


@click.group()
def campaign() -> None:
    """Write or check a campaign file."""


@campaign.command("init")
@click.argument("path", type=click.Path(dir_okay=False, path_type=Path), default=Path("campaign.toml"))
@click.option("--force", is_flag=True, help="Overwrite an existing file.")
def init(path: Path, force: bool) -> None:
    """Write the commented default campaign (the paper's 864-gait grid) to PATH."""
    if path.exists() and not force:
        raise click.ClickException(f"{path} exists; choose another name or pass --force to overwrite it")
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(template_text())
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    click.echo(f"wrote {path}; edit it, then `finbench campaign check {path}`")


@campaign.command("check")
@click.argument("path", type=click.Path(dir_okay=False, path_type=Path))
def check(path: Path) -> None:
    """Validate PATH and summarise the planned gaits."""
    try:
        config = cp.load(path)
    except cp.CampaignError as exc:
        raise click.ClickException(str(exc)) from None
    steps = cp.plan(config)
    actions = Counter(s.action for s in steps)
    outside = sum(not s.attainable for s in steps)
    click.echo(
        f"{path}: ok: campaign {config.campaign_id}, material {config.material}, fin {config.fin_id}, "
        f"{len(steps)} gaits in {config.order} order ({outside} outside Eq. 1; policy {config.attainable_policy}: "
        + ", ".join(f"{n} {a}" for a, n in sorted(actions.items()))
        + ")"
    )
