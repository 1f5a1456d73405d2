"""The package layers: every import in protocol, domain, bench and analysis points down (protocol <- domain <- bench
<- analysis), never up. The CLI loads analysis commands by name (bench/cli.py), which is not an import."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LAYERS = ("protocol", "domain", "bench", "analysis")  #: lowest first


def imported_packages(source: str) -> list[tuple[int, str]]:
    """(line, top-level package) of every import statement in a module, also those inside functions."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name.split(".")[0]) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module.split(".")[0]))
    return out


def upward_imports(root: Path) -> list[str]:
    """'file:line: layer -> higher layer' for every import that points up."""
    bad = []
    for rank, layer in enumerate(LAYERS):
        for path in sorted((root / layer).rglob("*.py")):
            for line, package in imported_packages(path.read_text(encoding="utf-8")):
                if package in LAYERS and LAYERS.index(package) > rank:
                    bad.append(f"{path.relative_to(root)}:{line}: {layer} -> {package}")
    return bad


def test_no_import_points_up() -> None:
    assert upward_imports(ROOT) == []


def test_every_layer_is_a_package_that_the_check_reads() -> None:
    for layer in LAYERS:
        assert (ROOT / layer / "__init__.py").exists()
        assert len(list((ROOT / layer).rglob("*.py"))) > 3


def test_the_check_finds_an_upward_import_even_inside_a_function(tmp_path: Path) -> None:
    for layer in LAYERS:
        (tmp_path / layer).mkdir()
    (tmp_path / "domain" / "a.py").write_text("import numpy\nfrom protocol import messages\n")
    (tmp_path / "bench" / "b.py").write_text("def f():\n    from analysis.extract import x\n    return x\n")
    (tmp_path / "protocol" / "c.py").write_text("import domain.gait as g\nfrom . import local\n")
    (tmp_path / "analysis" / "d.py").write_text("from bench import runner\nfrom domain import gait\n")
    assert upward_imports(tmp_path) == ["protocol/c.py:1: protocol -> domain", "bench/b.py:2: bench -> analysis"]
