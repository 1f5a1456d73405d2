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


class _WarningsUI:
    """What campaign_dir's checks say while `check` runs: warnings on stderr (yellow on a terminal)."""

    def warn(self, line: str) -> None:
        import logging
        import sys

        from bench.logs import styled

        click.echo(styled(f"warning: {line}", logging.WARNING, sys.stderr), err=True)


@campaign.command("check")
@click.argument("path", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--device", help="Also connect to this device (HELLO/INFO) and check the calibration's board.")
@click.option("--accept-calibration", is_flag=True, help="A calibration of another board is a warning, as in run.")
def check(path: Path, device: str | None, accept_calibration: bool) -> None:
    """Validate PATH as `finbench run` would (keys, device URL and material, calibration file: present and fresh;
    with --device its board too), summarise the planned gaits and estimate the tank time."""
    import datetime as dt

    from bench import campaign_dir
    from bench.calibration import CalibrationError
    from bench.device import DeviceError
    from bench.estimate import duration, estimate
    from bench.transport import DeviceUrl, TransportError, check_url

    ui = _WarningsUI()
    try:
        config = cp.load(path, device)
        url = DeviceUrl.parse(config.device)
        campaign_dir.check_material(config, url)
        check_url(url)
        calibration = campaign_dir.load_calibration(config, dt.datetime.now(dt.UTC), ui)  # type: ignore[arg-type]
        board = _board(url, calibration, accept_calibration, ui) if device is not None else None
    except (cp.CampaignError, CalibrationError, campaign_dir.SetupError, TransportError) as exc:
        raise click.ClickException(str(exc)) from None
    except DeviceError as exc:
        raise click.ClickException(f"{url}: {exc}") from None
    steps = cp.plan(config)
    from bench import planner as pn

    try:
        pn.check_plan(config, steps, url)
    except cp.CampaignError as exc:
        raise click.ClickException(str(exc)) from None
    actions = Counter(s.action for s in steps)
    outside = sum(not s.attainable for s in steps)
    planned = pn.adaptive(config)
    click.echo(
        f"{path}: ok: campaign {config.campaign_id}, material {config.material}, fin {config.fin_id}, "
        + (f"a table of {len(steps)} gaits for the {config.plan_strategy} plan to choose from" if planned else
           f"{len(steps)} gaits in {config.order} order")
        + f" ({outside} outside Eq. 1; policy {config.attainable_policy}: "
        + ", ".join(f"{n} {a}" for a, n in sorted(actions.items()))
        + ")"
    )
    where = "" if calibration.is_nominal else f"{calibration.source} ({calibration.device_id or 'no board named'}, " \
        f"{calibration.created[:10]})"
    click.echo(f"calibration: {where or 'nominal scaling'}; device {url}"
               + (f": {board}" if board else " (not connected: give --device to check the calibration's board)"))
    if not planned:  # a planned campaign's estimate is its budget's (below), not the whole table's
        click.echo(estimate(config, steps, url).line())
    if planned:  # the planner measures a budget of these; its tank time scales with the gaits chosen
        cands = pn.candidates(steps)
        budget = pn.budget_gaits(config, len(cands))
        full = estimate(config, cands, url).device_s
        click.echo(f"plan {config.plan_strategy}: up to {budget} of the {len(cands)} candidate gaits (about "
                   f"{duration(full * budget / max(len(cands), 1))} of tank time at the mean gait"
                   + (f"; budget {config.plan_budget_hours:g} h" if config.plan_budget_hours else "")
                   + (f"; or until the estimated error is within thrust {config.plan_target_thrust_n:g} N / power "
                      f"{config.plan_target_power_w:g} W" if config.plan_target_thrust_n or config.plan_target_power_w
                      else "") + ")")


def _board(url, calibration, accept: bool, ui: _WarningsUI) -> str:  # type: ignore[no-untyped-def]
    """Connect, read INFO, compare the calibration's board; the line to print (refusal: SetupError)."""
    from bench import campaign_dir
    from bench.session import Session

    with Session.open(url) as session:
        info = session.info
    assert info is not None
    mismatch = campaign_dir.board_mismatch(calibration, info)
    if mismatch and not accept:
        raise campaign_dir.refuse_board(mismatch)
    if mismatch:
        ui.warn(f"{mismatch}: `run --accept-calibration` would use it anyway (recorded)")
    return f"{info.device_id}, firmware {info.firmware_build_id}" + ("" if mismatch else
                                                                     ", the calibration's board" if
                                                                     calibration.device_id else "")
