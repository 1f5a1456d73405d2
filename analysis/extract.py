"""One gait recording -> its dataset rows: per-gait values, per-cycle values, phase-resampled histories, flags."""

from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from analysis.cycle_stats import VALUE_NAMES, cycle_values_many, resample_cycles
from analysis.cycles import choose, detect_cycles
from analysis.kinematics import pitch_phase_deg, spo_from_pitch_lead
from analysis.quality import FLAG_NAMES, Thresholds, flags_for
from analysis.units import to_signals
from domain.attainable import attainable
from domain.gait import GAIT_COLUMNS, as_direction
from domain.recording.reader import Recording

GAIT_KEYS = GAIT_COLUMNS[:4]  #: the continuous gait columns (direction is read apart)
_STD_NAMES = {"thrust_n": "thrust_std_n", "lift_n": "lift_std_n", "side_n": "side_std_n", "power_w": "power_std_w"}
#: glibc mallopt parameters (malloc.h) and the values retain_freed_memory sets
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_MMAP_FROM, _TRIM_FROM = 32 << 20, 64 << 20
_retained: bool | None = None


def retain_freed_memory() -> bool:
    """Let this process reuse the memory it frees (glibc's malloc: arrays under 32 MB come from the heap, not a fresh
    mmap each, and the heap keeps up to 64 MB free instead of returning it). Extraction makes and frees ~10 MB of
    numpy arrays per gait; by default glibc hands most of them back and every later page is a page fault, ~35 % of
    extraction's CPU on the shared machine (issue 22, docs/performance.md). Once per process; left alone where the
    user set these two (MALLOC_MMAP_THRESHOLD_, MALLOC_TRIM_THRESHOLD_ or GLIBC_TUNABLES) or malloc is not glibc's.
    True when set."""
    global _retained
    if _retained is None:
        _retained = False
        tunables = os.environ.get("GLIBC_TUNABLES", "")
        if not any(k in os.environ for k in ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_")) and not any(
                k in tunables for k in ("mmap_threshold", "trim_threshold")):
            try:
                mallopt = ctypes.CDLL(None).mallopt
            except (OSError, AttributeError, TypeError):  # not glibc (macOS, Windows)
                return False
            _retained = bool(mallopt(_M_MMAP_THRESHOLD, _MMAP_FROM)) and bool(mallopt(_M_TRIM_THRESHOLD, _TRIM_FROM))
    return _retained


@dataclass(frozen=True)
class Settings:
    """What extraction keeps and how it measures (recorded in the dataset's meta.json)."""

    keep: tuple[int, int] | None = None  # inclusive steady-cycle range; None = the middle `keep_count`
    keep_count: int = 5
    bins: int = 100
    thresholds: Thresholds = field(default_factory=Thresholds)

    def kept(self, n_cycles: int) -> tuple[int, int]:
        """The inclusive range of steady cycles used for a gait of n_cycles (10 -> 4..8)."""
        if self.keep is not None:
            return self.keep
        k = min(self.keep_count, n_cycles)
        first = (n_cycles - k + 1) // 2 + 1
        return first, first + k - 1


@dataclass
class GaitRows:
    """Everything one gait contributes to the dataset."""

    gait: dict[str, Any]
    cycles: list[dict[str, Any]]
    histories: dict[str, np.ndarray]
    path: str = ""  #: the recording it came from (its folder is the run: analysis.dataset.assign_runs)


def _identity(rec: Recording) -> dict[str, Any]:
    g = rec.gait
    meta = rec.metadata
    row = {
        "campaign_id": meta.get("campaign_id", ""),
        "material": meta.get("material", ""),
        "fin_id": meta.get("fin_id", ""),
        "gait_id": g.get("gait_id") or meta.get("gait_id") or rec.path.stem,
        **{k: float(g.get(k, np.nan)) for k in GAIT_KEYS},
        "direction": int(as_direction(g.get("direction", 0))),
        "cycles_requested": int(g.get("cycles", 0)),
        "start_time": str(meta.get("start_time", "")),
    }
    row["attainable"] = bool(attainable(row["frequency_hz"], row["stroke_amplitude_deg"], row["pitch_amplitude_deg"]))
    return row


def extract_gait(rec: Recording, settings: Settings | None = None) -> GaitRows:
    """Detect cycles, keep the chosen ones, and compute every value, spread, history and flag of one gait."""
    settings = settings or Settings()
    ident = _identity(rec)
    sig = to_signals(rec)
    n = ident["cycles_requested"]
    f = ident["frequency_hz"]
    lead = float(pitch_phase_deg(ident["stroke_pitch_offset_deg"], ident["direction"]))
    cyc = detect_cycles(sig.t, sig.stroke_deg, sig.pitch_deg, sig.cycle, f, n, sig.fs, pitch_lead_deg=lead)
    keep = settings.kept(n)
    used = choose(cyc, keep)
    cycle_rows = []
    per_cycle = cycle_values_many(sig, cyc.starts, cyc.ends, f)
    for number, start, end, u, vals in zip(cyc.numbers, cyc.starts, cyc.ends, used, per_cycle, strict=True):
        vals["phase_offset_deg"] = float(spo_from_pitch_lead(vals.pop("pitch_lead_deg"), ident["direction"]))
        cycle_rows.append({"campaign_id": ident["campaign_id"], "material": ident["material"],
                           "gait_id": ident["gait_id"], "cycle": int(number), "used": bool(u),
                           "start_s": float(start), "end_s": float(end), **vals})
    used_rows = [r for r in cycle_rows if r["used"]]
    row = dict(ident)
    row.update(_means(used_rows))
    row["cycles_used"] = len(used_rows)
    row["cycle_source"] = cyc.source
    row.update(_truth(rec, [r["cycle"] for r in used_rows]))
    histories = _histories(sig, used_rows, settings.bins, ident)
    wanted = keep[1] - keep[0] + 1
    # (samples, channels) as the flags expect, stored channel by channel (Fortran order): the per-channel rail counts
    # then reduce contiguous memory (4x faster; a count of 0/1 values, so the same fractions)
    raw_counts = np.stack([rec.raw[k] for k in ("stroke_pot", "pitch_pot", "load_x", "load_y", "load_z",
                                                 "stroke_current", "pitch_current", "supply")]).T
    flags = flags_for(
        samples_lost=rec.samples_lost,
        link_errors=sum(int(rec.link.get(k, 0)) for k in ("crc", "length", "framing", "sequence_gap")),
        raw_counts=raw_counts,
        cycles_used=len(used_rows),
        cycles_wanted=wanted,
        cycles_detected=len(cyc.numbers),
        cycles_requested=n,
        commanded=(ident["stroke_amplitude_deg"], ident["pitch_amplitude_deg"]),
        measured=(row["measured_stroke_amplitude_deg"], row["measured_pitch_amplitude_deg"]),
        thrust_mean=row["thrust_n"],
        thrust_std=row["thrust_std_n"],
        cycles_disagree=cyc.disagree,
        cycle_source=cyc.source,
        th=settings.thresholds,
    )
    row["flags"] = ",".join(flags)
    row.update({f"flag_{name}": name in flags for name in FLAG_NAMES})
    return GaitRows(row, cycle_rows, histories)


def _means(rows: list[dict[str, Any]]) -> dict[str, float]:
    out: dict[str, float] = {}
    for name in VALUE_NAMES:
        vals = np.array([r[name] for r in rows], float)
        out[name] = float(vals.mean()) if len(vals) else float("nan")
        if name in _STD_NAMES:
            out[_STD_NAMES[name]] = float(vals.std(ddof=1)) if len(vals) > 1 else float("nan")
    for src, dst in (("stroke_amplitude_deg", "measured_stroke_amplitude_deg"),
                     ("pitch_amplitude_deg", "measured_pitch_amplitude_deg")):
        vals = np.array([r[src] for r in rows], float)
        out[dst] = float(np.mean(vals)) if len(vals) else float("nan")
    out["measured_phase_offset_deg"] = _circular_mean_deg(np.array([r["phase_offset_deg"] for r in rows], float))
    return out


def _circular_mean_deg(angles: np.ndarray) -> float:
    """Mean of angles (deg) on the circle, ignoring NaN; NaN if none (e.g. a gait with no pitch motion)."""
    a = angles[np.isfinite(angles)]
    if not len(a):
        return float("nan")
    return float(np.degrees(np.angle(np.mean(np.exp(1j * np.radians(a))))))


def _truth(rec: Recording, used: list[int]) -> dict[str, float]:
    if not rec.truth:
        return {}
    by_cycle = {int(t["cycle"]): t for t in rec.truth}
    picked = [by_cycle[c] for c in used if c in by_cycle]
    if not picked:
        return {"truth_thrust_n": float("nan"), "truth_power_w": float("nan")}
    return {"truth_thrust_n": float(np.mean([t["thrust_n"] for t in picked])),
            "truth_power_w": float(np.mean([t["power_w"] for t in picked]))}


def _histories(sig: Any, used_rows: list[dict[str, Any]], bins: int, ident: dict[str, Any]) -> dict[str, np.ndarray]:
    names = ("stroke_deg", "pitch_deg", "thrust_n", "power_w")
    keys = ("campaign_id", "material", "gait_id")
    if not used_rows:
        return {**{k: np.array([], object) for k in keys}, "cycle": np.array([], int), "bin": np.array([], int),
                "phase": np.array([]), **{k: np.array([]) for k in names}}
    cycles = [r["cycle"] for r in used_rows] + [-1]
    phase, stacks = resample_cycles(sig, [r["start_s"] for r in used_rows], [r["end_s"] for r in used_rows], bins)
    blocks = {k: np.concatenate([stacks[k], stacks[k].mean(axis=0, keepdims=True)]) for k in names}
    n_rows = len(cycles) * bins
    return {
        **{k: np.full(n_rows, ident[k], dtype=object) for k in keys},
        "cycle": np.repeat(np.array(cycles, int), bins),
        "bin": np.tile(np.arange(bins), len(cycles)),
        "phase": np.tile(phase, len(cycles)),
        **{k: blocks[k].reshape(-1) for k in names},
    }
