"""The paper's inverse tests: random and normal request sets, the weight simplex sweep, resumable and parallel."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from analysis.fom import figure_of_merit, tip_speed
from analysis.inverse.forward import ForwardModel, load_forward_model
from analysis.inverse.losses import DEFAULT_STEPS, StepSizes
from analysis.inverse.risk import NoIntervals, Risk, check_intervals
from analysis.inverse.search import SearchConfig, Selector
from analysis.inverse.threads import decision_threads
from domain.materials import MATERIALS

REQUESTS_DRAWN, REQUESTS_DROPPED = 1010, 10
REQUEST_LIMIT_N = 1.2
NORMAL_MEAN_N, NORMAL_SD_N = 0.5, 0.594
REST_GAIT = (1.0, 0.0, 0.0, 0.0, 0.0)
METRICS = ("mean_loss_thrust_n", "mean_loss_kinematic", "mean_loss_power_w", "mean_fom", "mean_loss_eta")


def request_set(kind: str, seed: int, n: int = REQUESTS_DRAWN) -> np.ndarray:
    """n thrust requests (N): 'random' uniform on [-1.2, 1.2]; 'normal' N(0.5, 0.594) truncated to [-1.2, 1.2].

    Truncation (redraw outside the range) is our reading of the paper's table, whose normal set has mean 0.39,
    sd 0.47 and extremes -1.18 / 1.19. The caller drops the first REQUESTS_DROPPED (start from rest).
    """
    rng = np.random.default_rng(seed)
    if kind == "random":
        return rng.uniform(-REQUEST_LIMIT_N, REQUEST_LIMIT_N, n)
    if kind != "normal":
        raise ValueError(f"request set must be 'random' or 'normal', got {kind!r}")
    out = np.empty(0)
    while len(out) < n:
        x = rng.normal(NORMAL_MEAN_N, NORMAL_SD_N, 2 * n)
        out = np.concatenate([out, x[np.abs(x) <= REQUEST_LIMIT_N]])
    return out[:n]


def request_summary(requests: np.ndarray) -> dict[str, float]:
    """The paper's summary-statistics table for one set (after dropping the first ten)."""
    q1, med, q3 = np.quantile(requests, [0.25, 0.5, 0.75])
    return {"mean": float(requests.mean()), "sd": float(requests.std(ddof=1)), "min": float(requests.min()),
            "q1": float(q1), "median": float(med), "q3": float(q3), "max": float(requests.max()),
            "pct_below_0": float(100 * np.mean(requests < 0))}


def weight_grid(step: float = 0.05) -> np.ndarray:
    """Every (w_T, w_K, w_P) on the simplex in `step` increments: 231 rows for 0.05, each summing to 1 exactly."""
    n = int(round(1 / step))
    rows = [(i, j, n - i - j) for i in range(n, -1, -1) for j in range(n - i + 1)]
    return np.array(rows, float) / n


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep computes; its hash keys the results so changed settings are never mixed with old ones."""

    models: str = "analytic"
    family: str = "dnn"
    materials: tuple[str, ...] = MATERIALS
    request_sets: tuple[str, ...] = ("random", "normal")
    algorithm: str = "gps"
    weight_step: float = 0.05
    seed: int = 2025
    chunk_weights: int = 33
    requests_drawn: int = REQUESTS_DRAWN
    steps: StepSizes = DEFAULT_STEPS
    config: SearchConfig = field(default_factory=SearchConfig)
    risk: Risk = field(default_factory=Risk)

    def __post_init__(self) -> None:
        if self.chunk_weights < 1:
            raise ValueError(f"--chunk must be at least 1 weight combination per work unit, got {self.chunk_weights}")

    def digest(self) -> str:
        """Short hash of every setting (neutral risk settings leave it as it was before they existed)."""
        d = asdict(self)
        if self.risk == Risk():
            d.pop("risk")
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:12]


@dataclass(frozen=True)
class Chunk:
    """One unit of work: a material, a request set and a slice of the weight grid, run in lockstep."""

    material: str
    request_set: str
    first: int
    stop: int

    def key(self, spec: SweepSpec) -> str:
        """Identity in the results file."""
        return f"{spec.digest()}/{self.material}/{self.request_set}/{self.first}-{self.stop}"


def chunks(spec: SweepSpec) -> list[Chunk]:
    """Every chunk of the sweep, in a fixed order."""
    n = len(weight_grid(spec.weight_step))
    return [Chunk(m, s, a, min(a + spec.chunk_weights, n)) for m in spec.materials for s in spec.request_sets
            for a in range(0, n, spec.chunk_weights)]


def run_sequences(selector: Selector, requests: np.ndarray, weights: np.ndarray, seed: int = 0) -> list[dict]:
    """Each weight row flies the whole request sequence (the chosen gait is the next decision's current gait);
    all rows decide together, one batched search per request. Statistics over the requests after the tenth."""
    bsz = len(weights)
    current = np.tile(np.array(REST_GAIT), (bsz, 1))
    sums = np.zeros((bsz, len(METRICS)))
    for j, target in enumerate(requests):
        res = selector.select_batch(current, np.full(bsz, target), weights, seed + j)
        current = res.gait
        if j < REQUESTS_DROPPED:
            continue
        fom = figure_of_merit(np.abs(res.thrust_n), res.power_w, tip_speed(res.gait[:, 1], res.gait[:, 0]))
        vals = np.column_stack([res.loss_thrust, res.loss_kinematic, res.loss_power, fom, res.loss_eta])
        sums += np.nan_to_num(vals)
    means = sums / (len(requests) - REQUESTS_DROPPED)
    return [{"w_t": float(w[0]), "w_k": float(w[1]), "w_p": float(w[2]),
             **{m: float(v) for m, v in zip(METRICS, row, strict=True)}} for w, row in zip(weights, means, strict=True)]


_MODELS: dict[tuple[str, str, str], ForwardModel] = {}


def run_chunk(spec: SweepSpec, chunk: Chunk) -> dict[str, Any]:
    """Compute one chunk (in a worker process; one torch thread); returns its results line."""
    key = (spec.models, chunk.material, spec.family)
    if key not in _MODELS:
        _MODELS[key] = load_forward_model(spec.models, chunk.material, spec.family)
    decision_threads(1)  # after the load, so torch is imported and pinned; the workers are the parallelism
    selector = Selector(_MODELS[key], spec.algorithm, spec.steps, spec.config, risk=spec.risk)
    requests = request_set(chunk.request_set, spec.seed, spec.requests_drawn)
    rows = run_sequences(selector, requests, weight_grid(spec.weight_step)[chunk.first:chunk.stop], spec.seed)
    for r in rows:
        r.update(material=chunk.material, request_set=chunk.request_set)
    return {"key": chunk.key(spec), "rows": rows}


def read_results(path: Path) -> dict[str, list[dict]]:
    """Completed chunks of a results file (JSON lines); a torn last line (killed mid-write) is ignored."""
    done: dict[str, list[dict]] = {}
    if not path.exists():
        return done
    for line in path.read_text().splitlines():
        try:
            entry = json.loads(line)
        except json.JSONDecodeError:
            continue
        done[entry["key"]] = entry["rows"]
    return done


def _append(path: Path, entry: dict[str, Any]) -> None:
    """Append one results line and fsync it (a newline first if a torn line was left behind)."""
    with path.open("ab") as fh:
        if fh.tell() and not path.read_bytes().endswith(b"\n"):
            fh.write(b"\n")
        fh.write(json.dumps(entry).encode() + b"\n")
        fh.flush()
        os.fsync(fh.fileno())


class SweepError(ValueError):
    """A sweep that cannot start (an unknown material, a model missing or unusable); one line naming the fix."""


def check_models(spec: SweepSpec) -> list[str]:
    """Every material known and its forward model loadable (into this process's cache, which forked workers
    inherit); SweepError listing every one that is not, with the fix. SweepError too for --risk/--max-spread on a
    model without prediction intervals (analysis.inverse.risk.check_intervals); returns the notes to print (a
    power ceiling judged on the mean of such a model)."""
    unknown = [m for m in spec.materials if m not in MATERIALS]
    if unknown:
        raise SweepError(f"unknown material(s) {', '.join(unknown)} in --materials (known: {', '.join(MATERIALS)})")
    sets = [s for s in spec.request_sets if s not in ("random", "normal")]
    if sets:
        raise SweepError(f"unknown request set(s) {', '.join(sets)} in --sets (known: random, normal)")
    problems = []
    for material in spec.materials:
        key = (spec.models, material, spec.family)
        if key in _MODELS:
            continue
        try:
            _MODELS[key] = load_forward_model(spec.models, material, spec.family)
        except (ValueError, RuntimeError, OSError) as exc:  # ModelLoadError, DatasetError, UnknownFamilyError
            problems.append((material, str(exc).splitlines()[0]))
    if problems:
        have = [m for m in spec.materials if m not in {p for p, _ in problems}]
        raise SweepError(f"no usable {spec.family} model for {', '.join(p for p, _ in problems)} in {spec.models} "
                         f"({problems[0][1]}); train them, or sweep only "
                         + (f"--materials {','.join(have)}" if have else "the materials that have one"))
    notes = []
    for material in spec.materials:
        name = (f"analytic ({material})" if spec.models == "analytic"
                else f"{spec.models} ({material}, {spec.family})")
        try:
            note = check_intervals(_MODELS[(spec.models, material, spec.family)], spec.risk, name)
        except NoIntervals as exc:
            raise SweepError(str(exc)) from None
        if note:
            notes.append(note)
    return notes


#: SweepSpec field -> the `finbench sweep` option that sets it (messages name the option)
_OPTIONS = {"models": "MODELS", "family": "--family", "materials": "--materials", "request_sets": "--sets",
            "algorithm": "--algorithm", "seed": "--seed", "chunk_weights": "--chunk", "risk.kappa": "--risk",
            "risk.max_spread_n": "--max-spread", "risk.max_power_w": "--max-power"}


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _shown(value: Any) -> str:
    """A setting as the command line gives it (a list comma-separated)."""
    return ",".join(map(str, value)) if isinstance(value, list) else str(value)


def spec_record(spec: SweepSpec) -> dict[str, Any]:
    """What OUT/spec.json holds: the digest and every setting (as JSON reads them back)."""
    return json.loads(json.dumps({"digest": spec.digest(), **asdict(spec)}))


def check_resume(spec: SweepSpec, out: Path) -> None:
    """Refuse (SweepError, one line) to run into an OUT that holds a sweep of other settings (its spec.json, or
    results.jsonl lines of another digest): results of two settings would be mixed in one file and its spec.json
    overwritten. Identical settings resume."""
    path, new = out / "spec.json", spec_record(spec)
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            raise SweepError(f"{path} is not a readable sweep spec.json: {out} may hold something else; give a new "
                             "--out (nothing was written)") from None
        if isinstance(old, dict) and old.get("digest") == new["digest"]:
            return
        a, b = _flat(old) if isinstance(old, dict) else {}, _flat(new)
        diff = [f"{_OPTIONS.get(k, k)} {_shown(a.get(k, '(unset)'))} -> {_shown(b.get(k))}" for k in b
                if k != "digest" and a.get(k) != b.get(k)]
        raise SweepError(f"{out} holds a sweep with other settings ({'; '.join(diff) or 'digest ' + str(old)}): "
                         "resuming it would mix their results; give a new --out, or the same settings to resume "
                         "(nothing was written)")
    others = {key.split("/", 1)[0] for key in read_results(out / "results.jsonl")} - {new["digest"]}
    if others:
        raise SweepError(f"{out}/results.jsonl holds results of other sweep settings (digest "
                         f"{', '.join(sorted(others))}) and no spec.json: give a new --out (nothing was written)")


def run_sweep(spec: SweepSpec, out_dir: Path | str, jobs: int = 1, limit: int | None = None,
              progress: bool = True) -> list[dict]:
    """Run every chunk not yet in OUT/results.jsonl (at most `limit` new ones), appending each as it completes.

    Returns all rows of this spec found in the file afterwards.
    """
    check_models(spec)  # before any worker starts: a missing model is one line, not 42 failing chunks
    out = Path(out_dir)
    check_resume(spec, out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "results.jsonl"
    (out / "spec.json").write_text(json.dumps({"digest": spec.digest(), **asdict(spec)}, indent=1))
    done = read_results(path)
    todo = [c for c in chunks(spec) if c.key(spec) not in done][:limit]
    finished = sum(c.key(spec) in done for c in chunks(spec))  # the bar counts these as done, not the skipped
    for entry in _execute(spec, todo, jobs, progress, finished):
        _append(path, entry)
    return rows_for(spec, read_results(path))


def _execute(spec: SweepSpec, todo: list[Chunk], jobs: int, progress: bool, skipped: int) -> Iterator[dict]:
    """Results of the chunks as they complete, with a tqdm bar (ETA) over chunks."""
    from tqdm import tqdm

    bar = tqdm(total=len(todo) + skipped, initial=skipped, unit="chunk", disable=not progress, desc="sweep")
    try:
        if jobs <= 1:
            for c in todo:
                yield run_chunk(spec, c)
                bar.update()
            return
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = [pool.submit(run_chunk, spec, c) for c in todo]
            for fut in as_completed(futures):
                yield fut.result()
                bar.update()
    finally:
        bar.close()


def rows_for(spec: SweepSpec, done: dict[str, list[dict]]) -> list[dict]:
    """The rows of this spec's chunks, in chunk order (complete or not)."""
    return [r for c in chunks(spec) for r in done.get(c.key(spec), [])]


def headline(rows: list[dict]) -> dict[str, dict[str, float]]:
    """Per material and request set: (0.8, 0, 0.2) against (1, 0, 0): thrust loss added (N), power saved (W, %)."""
    out: dict[str, dict[str, float]] = {}
    for r in rows:
        if (r["w_t"], r["w_k"], r["w_p"]) not in ((0.8, 0.0, 0.2), (1.0, 0.0, 0.0)):
            continue
        out.setdefault(f"{r['material']}/{r['request_set']}", {})["a" if r["w_t"] == 0.8 else "b"] = r  # type: ignore
    result = {}
    for name, pair in out.items():
        if len(pair) == 2:
            a, b = pair["a"], pair["b"]  # type: ignore[index]
            saved = b["mean_loss_power_w"] - a["mean_loss_power_w"]
            result[name] = {"thrust_loss_added_n": a["mean_loss_thrust_n"] - b["mean_loss_thrust_n"],
                            "power_saved_w": saved, "power_saved_pct": 100 * saved / b["mean_loss_power_w"],
                            "power_at_1_0_0_w": b["mean_loss_power_w"], "power_at_08_0_02_w": a["mean_loss_power_w"]}
    return result
