"""Campaign planning (pure): a campaign TOML file -> a validated config -> the ordered list of gait steps."""

from __future__ import annotations

import hashlib
import itertools
import tomllib
from dataclasses import MISSING, asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from domain import materials
from domain.gait import DIRECTIONS, Gait
from domain.tables import PAPER_GRID
from protocol.messages import LIMITS

ORDERS = ("table", "shuffled", "blocked")
ATTAINABLE_POLICIES = ("run", "skip", "clip")
TARE_POLICIES = ("every_gait", "once", "every_n")
STALE_ACTIONS = ("warn", "refuse")
#: [plan] strategy: `table` measures every gait of the table in `order.mode`; `adaptive` and `random` measure a
#: budget of the table's gaits chosen one at a time by a planner (bench.planner; docs/campaign.md, "Adaptive campaigns")
STRATEGIES = ("table", "adaptive", "random")
DEFAULT_CHECKLIST = (
    "Tank filled to the mark and the water still",
    "Fin {fin_id} mounted and its screws tight",
    "Cables to the servos, potentiometers and load cell connected and strain-relieved",
    "Nothing touching the fin or the load cell",
)


class CampaignError(ValueError):
    """A campaign file is invalid; the message names the file, the key, the allowed values and the fix."""


@dataclass(frozen=True)
class GaitStep:
    """A gait in the campaign's planned order: what is commanded, what was asked, and the attainable decision."""

    index: int
    gait: Gait  #: commanded (after clipping)
    requested: Gait  #: as the grid listed it
    attainable: bool  #: whether `requested` lies inside Eq. 1
    policy: str  #: the campaign's attainable-region policy
    action: str  #: run | skip | clip: what the policy did with this gait

    @property
    def gait_id(self) -> str:
        """The gait's id at its position of the planned order (domain.gait.Gait.gait_id)."""
        return self.gait.gait_id(self.index)

    def to_dict(self) -> dict[str, Any]:
        """Everything a recording or the journal stores about the step."""
        return {
            "index": self.index,
            "gait_id": self.gait_id,
            "gait": self.gait.to_dict(),
            "requested": self.requested.to_dict(),
            "attainable": self.attainable,
            "policy": self.policy,
            "action": self.action,
        }


@dataclass(frozen=True)
class Campaign:
    """A validated campaign: every key of docs/campaign.md with its default filled in."""

    campaign_id: str
    material: str
    fin_id: str
    operator: str
    device: str
    sample_rate_hz: int = 1000
    block_samples: int = 20
    watchdog_ms: int = 1000
    calibrated_hz: float = 40.0  #: rate of each recording's /fin/calibrated topic (domain.recording.calibrated); 0: off
    cycles: int = 10
    settle_s: float = 0.5
    rest_s: float = 2.0
    retries: int = 2
    max_sample_loss: float = 0.001
    max_consecutive_failed_gaits: int = 3  #: the stop guard: halt (resumable) after this many failed gaits in a row
    tare_policy: str = "every_gait"
    tare_every_n: int = 1
    tare_samples: int = 500
    grid: dict[str, list[float]] = field(default_factory=lambda: {k: list(v) for k, v in PAPER_GRID.items()})
    directions: tuple[str, ...] = ("forward",)
    order: str = "table"
    seed: int = 0
    attainable_policy: str = "run"
    clip_margin_deg: float = 0.5
    calibration_file: str = ""
    calibration_max_age_days: float = 30.0
    calibration_on_stale: str = "warn"
    checklist: tuple[str, ...] = DEFAULT_CHECKLIST
    #: [plan]: how the gaits are chosen (STRATEGIES); adaptive / random: the candidates are the table's gaits
    plan_strategy: str = "table"
    plan_budget_gaits: int = 0  #: gaits to measure; 0: a quarter of the candidates (rounded up)
    plan_budget_hours: float = 0.0  #: estimated tank hours to spend (bench.estimate); 0: no limit
    plan_target_thrust_n: float = 0.0  #: stop once the estimated thrust error (GP leave-one-out RMSE) is below; 0: off
    plan_target_power_w: float = 0.0  #: ... and the power error (both must hold when both are set); 0: off
    plan_seed_gaits: int = 24  #: the space-filling seed design measured before the planner chooses
    plan_seed: int = 0  #: seeds the seed design (adaptive) or the draw (random)
    source_path: str = ""
    source_text: str = ""

    @property
    def source_sha256(self) -> str:
        """Checksum of the campaign file as read (the journal pins it for resume)."""
        return hashlib.sha256(self.source_text.encode()).hexdigest()

    @property
    def calibration_path(self) -> Path | None:
        """calibration.file resolved: a relative path is relative to the campaign file's folder, never to the
        working directory (None: no file, the nominal scaling)."""
        if not self.calibration_file:
            return None
        path = Path(self.calibration_file).expanduser()
        if path.is_absolute() or not self.source_path or self.source_path.startswith("<"):
            return path
        return Path(self.source_path).parent / path

    def to_dict(self) -> dict[str, Any]:
        """The config as plain data (recorded in every MCAP file), without the source text."""
        d = asdict(self)
        d.pop("source_text")
        return d


def plan(campaign: Campaign) -> list[GaitStep]:
    """The ordered gait steps: the grid in the chosen order, each with its attainable-region decision.

    Table order nests as the paper's table lists its rows: stroke, pitch, frequency, offset (innermost), then
    direction (a backward twin right after its forward gait). `blocked` runs frequencies in ascending order, table
    order within each; `shuffled` permutes the table order with numpy's PCG64 seeded by `campaign.seed`.
    """
    g = campaign.grid
    table = [
        Gait(f, s, p, o, d)
        for s, p, f, o, d in itertools.product(
            g["stroke_amplitude_deg"],
            g["pitch_amplitude_deg"],
            g["frequency_hz"],
            g["stroke_pitch_offset_deg"],
            campaign.directions,
        )
    ]
    if campaign.order == "shuffled":
        perm = np.random.Generator(np.random.PCG64(campaign.seed)).permutation(len(table))
        table = [table[i] for i in perm]
    elif campaign.order == "blocked":
        table = sorted(table, key=lambda gait: gait.frequency_hz)  # stable: table order within a block
    steps = []
    for index, requested in enumerate(table):
        inside = requested.attainable
        commanded, action = requested, "run"
        if not inside and campaign.attainable_policy == "skip":
            action = "skip"
        elif not inside and campaign.attainable_policy == "clip":
            commanded, action = requested.clipped(campaign.clip_margin_deg), "clip"
        steps.append(GaitStep(index, commanded, requested, inside, campaign.attainable_policy, action))
    return steps


def tare_due(campaign: Campaign, run_position: int) -> bool:
    """Whether to tare before the gait at `run_position` (0-based count of gaits run in this session)."""
    if campaign.tare_policy == "every_gait":
        return True
    if campaign.tare_policy == "once":
        return run_position == 0
    return run_position % campaign.tare_every_n == 0


# ------------------------------------------------------------------------------------------------ loading


def load(path: str | Path, device_override: str | None = None) -> Campaign:
    """Read and validate a campaign file; raise CampaignError naming the file and key on any problem."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise CampaignError(f"{path}: cannot read the campaign file ({exc.strerror}); check the path") from exc
    except UnicodeDecodeError as exc:
        raise CampaignError(f"{path}: not UTF-8 text (byte {exc.start}); save the campaign file as UTF-8") from None
    return parse(text, str(path), device_override)


def parse(text: str, source: str = "<campaign>", device_override: str | None = None) -> Campaign:
    """Validate campaign TOML text (see docs/campaign.md for every key)."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CampaignError(f"{source}: not valid TOML ({exc}); fix the syntax at that line") from exc
    r = _Reader(doc, source)
    c = r.table("campaign", {"id", "material", "fin_id", "operator", "device"})
    s = r.table("sampling", {"sample_rate_hz", "block_samples", "watchdog_ms", "calibrated_hz"})
    gt = r.table("gait", {"cycles", "settle_s", "rest_s", "retries", "max_sample_loss", "max_consecutive_failed_gaits"})
    t = r.table("tare", {"policy", "every_n", "samples"})
    gr = r.table("grid", set(PAPER_GRID) | {"directions"})
    o = r.table("order", {"mode", "seed"})
    a = r.table("attainable", {"policy", "clip_margin_deg"})
    cal = r.table("calibration", {"file", "max_age_days", "on_stale"})
    ck = r.table("checklist", {"items"})
    pl = r.table("plan", {"strategy", "budget_gaits", "budget_hours", "target_thrust_n", "target_power_w",
                          "seed_gaits", "seed"})
    r.no_extra_tables({"campaign", "sampling", "gait", "tare", "grid", "order", "attainable", "calibration",
                       "checklist", "plan"})

    material = r.choice(c, "campaign.material", materials.names(), None)
    fin_id = r.string(c, "campaign.fin_id", None)
    device = device_override or r.string(c, "campaign.device", None)
    grid = {k: r.number_list(gr, f"grid.{k}", list(PAPER_GRID[k])) for k in PAPER_GRID}
    _check_grid_ranges(grid, source)
    directions = tuple(r.string_list(gr, "grid.directions", list(D["directions"]), DIRECTIONS))
    checklist = tuple(r.string_list(ck, "checklist.items", list(DEFAULT_CHECKLIST), None))
    for item in checklist:  # placeholders: {fin_id}, {material}, {operator}; anything else is refused here
        try:
            item.format(fin_id="", material="", operator="")
        except (KeyError, IndexError, ValueError) as exc:
            raise CampaignError(f"{source}: checklist item {item!r} has a bad placeholder ({exc}); use {{fin_id}}, "
                                "{material} or {operator} (double a literal brace: {{ }})") from None
    campaign = Campaign(
        campaign_id=r.string(c, "campaign.id", f"{material}-{fin_id}"),
        material=material,
        fin_id=fin_id,
        operator=r.string(c, "campaign.operator", None),
        device=device,
        sample_rate_hz=r.integer(s, "sampling.sample_rate_hz", D["sample_rate_hz"],
                                 *_limit("CONFIGURE", "sample_rate_hz")),
        block_samples=r.integer(s, "sampling.block_samples", D["block_samples"], *_limit("CONFIGURE", "block_samples")),
        watchdog_ms=r.integer(s, "sampling.watchdog_ms", D["watchdog_ms"], *_limit("CONFIGURE", "watchdog_ms")),
        calibrated_hz=r.number(s, "sampling.calibrated_hz", D["calibrated_hz"], 0.0, 100000.0),
        cycles=r.integer(gt, "gait.cycles", D["cycles"], 1, int(_limit("SET_GAIT", "cycles")[1])),
        settle_s=r.number(gt, "gait.settle_s", D["settle_s"], 0.0, 60.0),
        rest_s=r.number(gt, "gait.rest_s", D["rest_s"], 0.0, 600.0),
        retries=r.integer(gt, "gait.retries", D["retries"], 0, 20),
        max_sample_loss=r.number(gt, "gait.max_sample_loss", D["max_sample_loss"], 0.0, 1.0),
        max_consecutive_failed_gaits=r.integer(gt, "gait.max_consecutive_failed_gaits",
                                               D["max_consecutive_failed_gaits"], 0, 100000),
        tare_policy=r.choice(t, "tare.policy", TARE_POLICIES, D["tare_policy"]),
        tare_every_n=r.integer(t, "tare.every_n", D["tare_every_n"], 1, 100000),
        tare_samples=r.integer(t, "tare.samples", D["tare_samples"], *_limit("TARE", "samples")),
        grid=grid,
        directions=directions,
        order=r.choice(o, "order.mode", ORDERS, D["order"]),
        seed=r.integer(o, "order.seed", D["seed"], 0, 2**63 - 1),
        attainable_policy=r.choice(a, "attainable.policy", ATTAINABLE_POLICIES, D["attainable_policy"]),
        clip_margin_deg=r.number(a, "attainable.clip_margin_deg", D["clip_margin_deg"], 0.0, 30.0),
        calibration_file=r.string(cal, "calibration.file", D["calibration_file"]),
        calibration_max_age_days=r.number(cal, "calibration.max_age_days", D["calibration_max_age_days"], 0.0, 36500.0),
        calibration_on_stale=r.choice(cal, "calibration.on_stale", STALE_ACTIONS, D["calibration_on_stale"]),
        checklist=checklist,
        plan_strategy=r.choice(pl, "plan.strategy", STRATEGIES, D["plan_strategy"]),
        plan_budget_gaits=r.integer(pl, "plan.budget_gaits", D["plan_budget_gaits"], 0, 10_000_000),
        plan_budget_hours=r.number(pl, "plan.budget_hours", D["plan_budget_hours"], 0.0, 100_000.0),
        plan_target_thrust_n=r.number(pl, "plan.target_thrust_n", D["plan_target_thrust_n"], 0.0, 100.0),
        plan_target_power_w=r.number(pl, "plan.target_power_w", D["plan_target_power_w"], 0.0, 1000.0),
        plan_seed_gaits=r.integer(pl, "plan.seed_gaits", D["plan_seed_gaits"], 1, 100_000),
        plan_seed=r.integer(pl, "plan.seed", D["plan_seed"], 0, 2**63 - 1),
        source_path=source,
        source_text=text,
    )
    if campaign.plan_strategy == "table":  # a budget or target set for a table campaign would be silently ignored
        for key in ("budget_gaits", "budget_hours", "target_thrust_n", "target_power_w"):
            if getattr(campaign, f"plan_{key}") != D[f"plan_{key}"]:
                raise r.fail(f"plan.{key}", "applies to strategy 'adaptive' or 'random' only (plan.strategy is "
                                            "'table', which measures every gait); set plan.strategy, or remove it")
    return campaign


#: grid key -> the device's (low, high) for it: protocol/definition.toml's SET_GAIT limits
_GRID_LIMITS = {key: LIMITS[("SET_GAIT", key)] for key in PAPER_GRID}
#: every Campaign field's default: the one place they are written is the dataclass above
D: dict[str, Any] = {f.name: f.default for f in fields(Campaign) if f.default is not MISSING}


def _limit(message: str, field_name: str) -> tuple[int, int]:
    """A CONFIGURE / TARE / SET_GAIT field's (low, high) from the protocol definition."""
    lo, hi = LIMITS[(message, field_name)]
    return int(lo or 0), int(hi or 0)


def _check_grid_ranges(grid: dict[str, list[float]], source: str) -> None:
    for key, values in grid.items():
        lo, hi = _GRID_LIMITS[key]
        bad = [v for v in values if not lo <= v <= hi]
        if bad:
            raise CampaignError(f"{source}: key 'grid.{key}' has {bad[0]:g} outside [{lo:g}, {hi:g}] (the device's "
                                f"SET_GAIT limits); remove or change it")
        if len(set(values)) != len(values):
            raise CampaignError(f"{source}: key 'grid.{key}' lists a value twice; list each value once")


class _Reader:
    """Typed access to a parsed TOML document; every failure names the file, the key and what is allowed."""

    def __init__(self, doc: dict[str, Any], source: str) -> None:
        self.doc, self.source = doc, source

    def fail(self, key: str, problem: str) -> CampaignError:
        return CampaignError(f"{self.source}: key '{key}' {problem}")

    def table(self, name: str, keys: set[str]) -> dict[str, Any]:
        value = self.doc.get(name, {})
        if not isinstance(value, dict):
            raise self.fail(name, f"must be a table [{name}], got {type(value).__name__}")
        extra = sorted(set(value) - keys)
        if extra:
            raise self.fail(f"{name}.{extra[0]}", f"is not a known key; allowed in [{name}]: {', '.join(sorted(keys))}")
        return value

    def no_extra_tables(self, names: set[str]) -> None:
        extra = sorted(set(self.doc) - names)
        if extra:
            raise self.fail(extra[0], f"is not a known table or key; allowed tables: {', '.join(sorted(names))}")

    def _get(self, t: dict[str, Any], key: str, default: Any) -> Any:
        leaf = key.split(".")[-1]
        if leaf not in t:
            if default is None:
                raise self.fail(key, "is required; add it (see `finbench campaign init` for a commented example)")
            return default
        return t[leaf]

    def string(self, t: dict[str, Any], key: str, default: str | None) -> str:
        v = self._get(t, key, default)
        if not isinstance(v, str):
            raise self.fail(key, f"must be a string, got {v!r}")
        if default is None and not v.strip():
            raise self.fail(key, "must not be empty")
        return v

    def choice(self, t: dict[str, Any], key: str, allowed: tuple[str, ...], default: str | None) -> str:
        v = self._get(t, key, default)
        if v not in allowed:
            raise self.fail(key, f"= {v!r} is not allowed; allowed values: {', '.join(allowed)}")
        return v

    def integer(self, t: dict[str, Any], key: str, default: int, lo: int, hi: int) -> int:
        v = self._get(t, key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(key, f"must be an integer in [{lo}, {hi}], got {v!r}")
        if not lo <= v <= hi:
            raise self.fail(key, f"= {v} is out of range; allowed: an integer in [{lo}, {hi}]")
        return v

    def number(self, t: dict[str, Any], key: str, default: float, lo: float, hi: float) -> float:
        v = self._get(t, key, default)
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.fail(key, f"must be a number in [{lo:g}, {hi:g}], got {v!r}")
        if not lo <= v <= hi:
            raise self.fail(key, f"= {v:g} is out of range; allowed: a number in [{lo:g}, {hi:g}]")
        return float(v)

    def number_list(self, t: dict[str, Any], key: str, default: list[float]) -> list[float]:
        v = self._get(t, key, default)
        if (not isinstance(v, list) or not v
                or any(isinstance(x, bool) or not isinstance(x, int | float) for x in v)):
            raise self.fail(key, f"must be a non-empty list of numbers, got {v!r}")
        return [float(x) for x in v]

    def string_list(self, t: dict[str, Any], key: str, default: list[str], allowed: tuple[str, ...] | None,
                    ) -> list[str]:
        v = self._get(t, key, default)
        if not isinstance(v, list) or not v or any(not isinstance(x, str) for x in v):
            raise self.fail(key, f"must be a non-empty list of strings, got {v!r}")
        if allowed is not None:
            bad = [x for x in v if x not in allowed]
            if bad or len(set(v)) != len(v):
                raise self.fail(key, f"= {v!r} is not allowed; allowed values (each at most once): "
                                     f"{', '.join(allowed)}")
        return v
