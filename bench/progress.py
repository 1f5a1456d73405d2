"""Terminal UI of a run: one tqdm bar (done/total, elapsed, ETA, current gait, the latest warning), live warnings
(yellow on a colour terminal; bench.logs), the Ctrl-C question. Every warning and gait outcome also goes to the
"finbench" logger (the campaign's DIR/finbench.log, --log-file)."""

from __future__ import annotations

import logging
import signal
import sys
import threading
from typing import Any

from tqdm import tqdm

from bench import logs
from bench.campaign import GaitStep

log = logs.get("run")
POSTFIX_WARNING_CHARS = 60  #: the latest warning, cut to this, is shown in the bar beside the count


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
        self.last_warning = ""
        self._step: GaitStep | None = None
        self._attempt = 1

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
        self._step, self._attempt = step, attempt
        log.debug("%s: attempt %d", step.gait_id, attempt)
        self._postfix()

    def _postfix(self) -> None:
        """The bar's text: the gait (and attempt), then the warning count and what the latest one said."""
        if self.bar is None or self._step is None:
            return
        again = f" (attempt {self._attempt})" if self._attempt > 1 else ""
        text = f"{self._step.gait_id}{again}"
        if self.warnings:
            last = self.last_warning
            if len(last) > POSTFIX_WARNING_CHARS:
                last = last[:POSTFIX_WARNING_CHARS - 3] + "..."
            text += f" warnings {self.warnings} (last: {last})"
        self.bar.set_postfix_str(text)

    def advance(self, step: GaitStep, state: str) -> None:
        if self.bar is not None:
            self.bar.update(1)
        if state != "done":
            self.warn(f"{step.gait_id}: {state}")
        else:
            log.info("%s: done", step.gait_id)

    def warn(self, line: str) -> None:
        self.warnings += 1
        self.last_warning = line
        log.warning(line, extra=logs.SHOWN)
        self.write(logs.styled(f"warning: {line}", logging.WARNING, self.stream))
        self._postfix()

    def note(self, line: str) -> None:
        """An informational line (a device change accepted on resume, where the live view goes)."""
        log.info(line, extra=logs.SHOWN)
        self.write(line)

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
