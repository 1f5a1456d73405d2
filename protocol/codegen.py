"""Regenerates the committed codecs from protocol/definition.toml; `--check` fails if any differs."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable
from pathlib import Path

from protocol import codegen_py
from protocol.spec import Definition, load

ROOT = Path(__file__).resolve().parent.parent


def targets() -> dict[Path, Callable[[Definition], str]]:
    """Every generated file and the function that produces its text."""
    out: dict[Path, Callable[[Definition], str]] = {ROOT / "protocol" / "messages.py": codegen_py.generate}
    try:  # the C generator lives beside this one once the firmware codec exists
        codegen_c = importlib.import_module("protocol.codegen_c")
    except ModuleNotFoundError:
        return out
    out.update({ROOT / rel: fn for rel, fn in codegen_c.targets().items()})
    codegen_can = importlib.import_module("protocol.codegen_can")  # the CAN mapping's constants ([can])
    out.update({ROOT / rel: fn for rel, fn in codegen_can.targets().items()})
    return out


def write_or_check(texts: dict[Path, Callable[[], str]], check: bool, command: str) -> int:
    """Write each generated file whose text changed, or with `check` name the stale ones; 1 if any is stale."""
    stale = []
    for path, fn in texts.items():
        text = fn()
        current = path.read_text(encoding="utf-8") if path.exists() else None
        if current == text:
            continue
        if check:
            stale.append(path)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
            print(f"wrote {_shown(path)}")
    for path in stale:
        print(f"stale generated file: {_shown(path)} (run `{command}`)", file=sys.stderr)
    return 1 if stale else 0


def _shown(path: Path) -> Path:
    """The path relative to the repository when it lies inside it."""
    return path.relative_to(ROOT) if path.is_relative_to(ROOT) else path


def main(argv: list[str] | None = None) -> int:
    """Write (or with --check, compare) every generated file."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--check", action="store_true", help="exit 1 if a committed file differs")
    args = ap.parse_args(argv)
    defn = load()
    texts = {path: (lambda fn=fn: fn(defn)) for path, fn in targets().items()}
    return write_or_check(texts, args.check, "python -m protocol.codegen")


if __name__ == "__main__":
    sys.exit(main())
