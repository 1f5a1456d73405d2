"""The committed firmware/core/generated/fin_domain.h equals a fresh generation from the domain, and its constants
are the domain's (same doubles, same Eq. 1)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from domain import attainable, channels, codegen

ROOT = Path(__file__).resolve().parents[2]
HEADER = ROOT / "firmware" / "core" / "generated" / "fin_domain.h"


def _defines(text: str) -> dict[str, str]:
    return dict(re.findall(r"^#define (\w+) (\S+)", text, re.M))


@pytest.mark.parametrize("path", sorted(codegen.targets(), key=str), ids=lambda p: str(Path(p).relative_to(ROOT)))
def test_committed_file_is_current(path: Path) -> None:
    """Each generated file equals what the generator writes now (rerun `python -m domain.codegen` if not)."""
    assert path.exists(), f"{path} is missing: run python -m domain.codegen"
    text = codegen.targets()[path]()
    assert path.read_text(encoding="utf-8") == text, f"{path} is stale: run python -m domain.codegen"


def test_check_mode_passes() -> None:
    """`python -m domain.codegen --check` exits 0 on the committed tree."""
    out = subprocess.run([sys.executable, "-m", "domain.codegen", "--check"], cwd=ROOT, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr


def test_check_mode_names_a_stale_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """--check exits 1 and names the file when it differs from a fresh generation (and writes nothing)."""
    stale = tmp_path / "fin_domain.h"
    stale.write_text("/* old */\n", encoding="utf-8")
    monkeypatch.setattr(codegen, "targets", lambda: {stale: codegen.generate_header})
    monkeypatch.setattr(codegen, "ROOT", tmp_path)
    assert codegen.main(["--check"]) == 1
    assert stale.read_text(encoding="utf-8") == "/* old */\n"
    assert codegen.main([]) == 0
    assert stale.read_text(encoding="utf-8") == codegen.generate_header()


def test_header_carries_the_domain() -> None:
    """Banner, Eq. 1's coefficients and every channel's nominal scaling, each a literal that reads back exactly."""
    text = HEADER.read_text(encoding="utf-8")
    first = text.splitlines()[0]
    assert "GENERATED" in first and "Do not edit" in first and "domain.codegen" in first
    d = _defines(text)
    assert float(d["FIN_DOMAIN_STROKE_LIMIT_INTERCEPT_DEG"]) == attainable.STROKE_LIMIT[0]
    assert float(d["FIN_DOMAIN_STROKE_LIMIT_SLOPE_DEG_PER_HZ"]) == attainable.STROKE_LIMIT[1]
    assert float(d["FIN_DOMAIN_PITCH_LIMIT_INTERCEPT_DEG"]) == attainable.PITCH_LIMIT[0]
    assert float(d["FIN_DOMAIN_PITCH_LIMIT_SLOPE_DEG_PER_HZ"]) == attainable.PITCH_LIMIT[1]
    for intercept, slope in (attainable.STROKE_LIMIT, attainable.PITCH_LIMIT):  # Eq. 1 as people read it
        assert f"{intercept!r} - {slope!r} * f" in text
    assert int(d["FIN_DOMAIN_ADC_CHANNELS"]) == len(channels.CHANNELS)
    listed = re.search(r"^#define FIN_DOMAIN_ADC_LIST\(X\) (.*)$", text, re.M)
    assert listed and listed.group(1) == " ".join(f"X({c.field.upper()})" for c in channels.CHANNELS)
    for i, c in enumerate(channels.CHANNELS):
        up = c.field.upper()
        assert int(d[f"FIN_DOMAIN_ADC_{up}"]) == i
        assert float(d[f"FIN_NOMINAL_{up}_ZERO_COUNTS"]) == c.zero_counts
        assert float(d[f"FIN_NOMINAL_{up}_PER_COUNT"]) == c.per_count


def test_generated_rule_is_eq1_in_c(tmp_path: Path) -> None:
    """fin_domain_attainable, compiled, agrees with domain.attainable.attainable on and around the boundary."""
    cc = os.environ.get("CC", "cc")
    src = tmp_path / "t.c"
    src.write_text('#include <stdio.h>\n#include "fin_domain.h"\nint main(void) {\n'
                   "    double f, s, p;\n"
                   '    while (scanf("%lf %lf %lf", &f, &s, &p) == 3)\n'
                   '        printf("%d\\n", fin_domain_attainable(f, s, p));\n'
                   "    return 0;\n}\n", encoding="utf-8")
    exe = tmp_path / "t"
    try:
        subprocess.run([cc, "-std=c11", "-Wall", "-Werror", f"-I{HEADER.parent}", str(src), "-o", str(exe)],
                       check=True, capture_output=True, timeout=60)
    except FileNotFoundError:
        pytest.skip("no C compiler")
    cases = [(f, s, p) for f in (0.75, 1.0, 1.5, 2.0) for s in (0.0, 36.9, 37.0, 52.0, 55.0, -1.0)
             for p in (0.0, 22.9, 23.0, 36.0, 55.0)]
    stdin = "".join(f"{f!r} {s!r} {p!r}\n" for f, s, p in cases)
    out = subprocess.run([str(exe)], input=stdin, capture_output=True, text=True, check=True, timeout=60).stdout
    got = [bool(int(x)) for x in out.split()]
    want = [bool(attainable.attainable(f, s, p)) for f, s, p in cases]
    assert got == want
