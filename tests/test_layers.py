"""The layer rule of ARCHITECTURE.md: layers import only downward; siblings do not import each other."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# rank of each layer; a module may import only layers of strictly lower rank (or its own package)
RANK = {
    "errors": 0, "_numba": 0, "_config": 0.05, "_validate": 0.5, "_nbmath": 0.25,
    "geometry": 1, "io": 1.5,  # io readers build geometry.Camera objects: io sits just above geometry
    "costs": 2, "optimize": 2, "refine": 2, "evaluate": 2, "fusion": 2, "planes": 2, "render": 2, "tracking": 2,
    "pipelines": 3,
}


def _layer(parts):
    return parts[0] if parts else None


def _imports(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    pkg = path.relative_to(ROOT).with_suffix("").parts  # ('stereo', 'costs', 'census')
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name.split(".")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = list(pkg[: len(pkg) - node.level])
                if path.name == "__init__.py":
                    base = list(pkg[: len(pkg) - node.level + 1])
                mod = base + (node.module.split(".") if node.module else [])
                if not node.module:
                    for a in node.names:
                        yield mod + [a.name]
                    continue
                yield mod
            elif node.module:
                yield node.module.split(".")


def _modules():
    return sorted(p for p in (ROOT / "stereo").rglob("*.py"))


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_layers_import_downward(path):
    parts = path.relative_to(ROOT / "stereo").with_suffix("").parts
    me = _layer(parts) if len(parts) > 1 else parts[0]
    if me == "__init__":
        return
    for mod in _imports(path):
        if mod[0] == "cli":
            pytest.fail(f"{path.name}: the library must not import the CLI")
        if mod[0] != "stereo" or len(mod) < 2:
            continue
        other = mod[1]
        if other == me or other not in RANK or me not in RANK:
            continue
        assert RANK[other] < RANK[me], f"{path.relative_to(ROOT)} imports stereo.{other}: {me} may not import it"


def test_cli_does_not_import_numba_at_top_level():
    for p in (ROOT / "cli").glob("*.py"):
        tree = ast.parse(p.read_text())
        for node in tree.body:
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                assert not any(n.startswith("numba") for n in names), p.name
