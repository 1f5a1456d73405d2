"""Terminal UI of a run: one tqdm bar (done/total, elapsed, ETA, current gait), live warnings, the Ctrl-C question."""

from __future__ import annotations

import signal
import sys
import threading
from typing import Any

from tqdm import tqdm

from bench.campaign import GaitStep


class TerminalUI:
    """Implements runner.UI on a terminal. Ctrl-C once asks "finish the gait or stop now"; twice stops now."""

    def __init__(self, interactive: bool | None = None, stream: Any = None) -> None:
        self.interactive = sys.stdin.isatty() if interactive is None else interactive
        self.stream = stream or sys.stderr
        self.bar: tqdm | None = None
        self._sigints = 0
        self._answer: str | None = None
        self._asking = False
        self._previous: Any = None
        self.warnings = 0

    def install(self) -> None:
        """Route SIGINT and SIGTERM to the question instead of a KeyboardInterrupt mid-write."""
        self._previous = signal.signal(signal.SIGINT, self._on_sigint)
        signal.signal(signal.SIGTERM, self._on_sigterm)

    def _on_sigint(self, signum: int, frame: Any) -> None:
        self._sigints += 1
        if self._sigints > 1 or not self.interactive:
            self._answer = "stop"
        elif not self._asking:
            self._asking = True
            threading.Thread(target=self._ask, daemon=True).start()

    def _on_sigterm(self, signum: int, frame: Any) -> None:
        self._answer = "stop"

    def _ask(self) -> None:
        self.write("\ninterrupted: [f]inish the current gait then stop, or [s]top now (actuators are stopped "
                   "either way)? ")
        try:
            line = sys.stdin.readline().strip().lower()
        except (OSError, ValueError):
            line = "s"
        self._answer = "finish" if line.startswith("f") else "stop"

    def interrupted(self) -> str | None:
        answer = self._answer
        if answer == "finish":
            self._answer = None
        return answer

    def start(self, total: int, done: int) -> None:
        self.bar = tqdm(total=total, initial=done, unit="gait", file=self.stream, dynamic_ncols=True,
                        bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}] {postfix}")

    def gait(self, step: GaitStep, attempt: int) -> None:
        if self.bar is not None:
            again = f" (attempt {attempt})" if attempt > 1 else ""
            self.bar.set_postfix_str(f"{step.gait_id}{again}" + (f" warnings {self.warnings}" if self.warnings else ""))

    def advance(self, step: GaitStep, state: str) -> None:
        if self.bar is not None:
            self.bar.update(1)
        if state != "done":
            self.warn(f"{step.gait_id}: {state}")

    def warn(self, line: str) -> None:
        self.warnings += 1
        self.write(f"warning: {line}")

    def write(self, line: str) -> None:
        if self.bar is not None:
            self.bar.write(line, file=self.stream)
        else:
            print(line, file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
