"""The reliability table: formats the figures the suite measured (python tests/reliability/report.py reprints it)."""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path
from typing import Any

FIGURES_FILE = Path(tempfile.gettempdir()) / "finbench-reliability-figures.json"


def _row(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def format_table(fig: dict[str, Any]) -> str:
    """Markdown tables: one row per fault class, then kill trials, fuzzing, bad inputs and the soak."""
    lines: list[str] = []
    if fig.get("faults"):
        lines += [_row(["fault class", "rate (URL options)", "gaits run", "gaits retried", "attempts",
                   "link errors counted", "samples missing in done gaits (counted)", "data lost in done gaits",
                   "outcome"]),
                  _row(["---"] * 9)]
    for f in fig.get("faults", []):
        lines.append(_row([f["fault"], f"`{f['options']}`", str(f["gaits"]), str(f["retried"]), str(f["attempts"]),
                           str(f["link_errors"]), str(f["missing"]), str(f["data_lost"]), f["outcome"]]))
    kill = fig.get("kill") or {}
    if kill:
        lines += ["", _row(["kill -9 trials", "kills landed", "survived", "done gaits checked (sha256)",
                                "re-run after kill"]), _row(["---"] * 5),
                  _row([str(kill["trials"]), str(kill.get("kills", "")), str(kill["survived"]),
                        str(kill["done_checked"]), str(kill["rerun"])])]
    if fig.get("fuzz"):
        lines += ["", _row(["fuzz target", "seconds", "executions", "crashes"]), _row(["---"] * 4)]
        for z in fig["fuzz"]:
            lines.append(_row([z["target"], f"{z['seconds']:g}", str(z["executions"]), str(z["crashes"])]))
    bad = fig.get("bad_inputs") or {}
    if bad:
        lines += ["", _row(["bad inputs tried", "commands", "one-line error + non-zero exit", "outputs untouched"]),
                  _row(["---"] * 4),
                  _row([str(bad["tried"]), str(bad["commands"]), str(bad["ok"]), str(bad["untouched"])])]
    bad20 = fig.get("bad_inputs_issue20") or {}
    if bad20:
        lines += ["", _row(["issue-20 bad inputs", "commands", "categories", "tracebacks", "accepted",
                            "mixed or overwritten"]), _row(["---"] * 6),
                  _row([str(bad20[k]) for k in ("tried", "commands", "categories", "tracebacks", "accepted",
                                                "mixed_or_overwritten")])]
    integrity = fig.get("integrity") or {}
    if integrity.get("flips"):
        lines += ["", _row(["single-bit flips in", "flips", "detected (one line)", "read back identical", "silent",
                            "tracebacks"]), _row(["---"] * 6)]
        for r in integrity["flips"]:
            lines.append(_row([r["target"], str(r["flips"]), str(r["detected"]), str(r["identical"]), str(r["silent"]),
                               str(r["tracebacks"])]))
    for key, head in (("resume_while_run", ["resume while run is active: trials", "second refused", "campaign intact"]),
                      ("two_runs", ["two simultaneous runs: pairs", "tracebacks", "one campaign, loser refused"]),
                      ("kill_before_hello", ["run killed before HELLO", "fin-sim orphans (by PID)"]),
                      ("kill_mid_run", ["run killed mid-run (after HELLO)", "fin-sim orphans (by PID)"])):
        if integrity.get(key):
            lines += ["", _row(head), _row(["---"] * len(head)), _row([str(v) for v in integrity[key].values()])]
    soak = fig.get("soak") or {}
    if soak:
        lines += ["", _row(["soak: simulated", "wall", "gaits", "process", "peak RSS (MiB)", "slope (MiB/sim h)",
                            "first-to-last (MiB)"]), _row(["---"] * 7)]
        for name, p in soak["processes"].items():
            lines.append(_row([f"{soak['simulated_h']:.2f} h", f"{soak['wall_s']:.0f} s", str(soak["gaits"]), name,
                               f"{p['peak_mib']:.1f}", f"{p['slope_mib_per_h']:+.2f}", f"{p['growth_mib']:+.1f}"]))
    return "\n".join(lines)


def main() -> int:
    """Prints the table of the last run (or of the JSON file named on the command line)."""
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else FIGURES_FILE
    if not path.exists():
        print(f"{path}: no figures yet; run `python -m pytest tests/reliability` first", file=sys.stderr)
        return 1
    print(format_table(json.loads(path.read_text())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
