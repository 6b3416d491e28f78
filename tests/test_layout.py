"""The package's layering, read from its source.

The subpackages form layers: a module may import from its own layer and the
layers below it, never from above (a lower layer that imported an upper one
would make the whole package one tangle again), and never a private (``_x``)
name of another module. Imports inside functions count too: a lazy import is
still a dependency. The references are the rules below, not the code.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "zmp_analysis"

#: What each layer may import (besides itself and ``zmp_analysis.errors``).
ALLOWED = {
    "io": set(),
    "model": {"io"},
    "dynamics": {"io", "model"},
    "controller": {"io", "model"},
    "analysis": {"io", "model", "dynamics"},
    "reporting": {"io", "model", "dynamics", "analysis", "controller"},
    "cli": {"io", "model", "dynamics", "analysis", "reporting", "controller"},
}


def _modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py"))


def _layer(path: Path) -> str | None:
    rel = path.relative_to(PACKAGE).parts
    return rel[0] if len(rel) > 1 else None


def _imports(path: Path, package: list[str] | None = None):
    """(line, absolute module, imported names) of every import in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    if package is None:
        package = ["zmp_analysis", *path.relative_to(PACKAGE).parent.parts]
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            yield node.lineno, module, [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, a.name, []


def test_every_module_is_in_a_known_layer():
    # A new subpackage must be placed in the layering on purpose.
    layers = {_layer(p) for p in _modules()} - {None}
    assert layers <= set(ALLOWED), layers - set(ALLOWED)


def _problems(path: Path, layer: str | None, package: list[str] | None = None) -> list[str]:
    problems = []
    for line, module, names in _imports(path, package):
        parts = module.split(".")
        if parts[0] != "zmp_analysis":
            continue
        if len(parts) == 1:
            # From the package itself only its version (set before any subpackage loads).
            bad = [n for n in names if n != "__version__"]
            if layer is not None and bad:
                problems.append(f"line {line}: from zmp_analysis import {', '.join(bad)}")
            continue
        target = parts[1]
        if layer is not None and target not in ALLOWED[layer] | {layer, "errors"}:
            problems.append(f"line {line}: {layer} imports {module}")
        private = [n for n in names if n.startswith("_") and not n.startswith("__")]
        if private:
            problems.append(f"line {line}: private names {private} from {module}")
    problems += _private_attributes(path)
    return problems


def _private_attributes(path: Path) -> list[str]:
    """``mod._x`` where ``mod`` is a module of this package imported by name."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    modules = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("zmp_analysis")):
            modules |= {a.asname or a.name for a in node.names}
        elif isinstance(node, ast.Import):
            modules |= {a.asname for a in node.names if a.asname and a.name.startswith("zmp_analysis")}
    return [
        f"line {node.lineno}: private attribute {node.value.id}.{node.attr}"
        for node in ast.walk(tree)
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
        and node.value.id in modules and node.attr.startswith("_") and not node.attr.startswith("__")
    ]


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_follow_the_layers(path):
    problems = _problems(path, _layer(path))
    assert not problems, "\n".join(problems)


def test_layering_check_catches_a_violation(tmp_path):
    # The check must be able to fail: an io module importing upwards, a private name, and
    # a relative import resolved against its own package.
    source = "from zmp_analysis.analysis.pipeline import _solve\nfrom ..reporting import report\nreport._decimate\n"
    fake = tmp_path / "x.py"
    fake.write_text(source)
    found = list(_imports(fake, ["zmp_analysis", "io"]))
    assert found == [(1, "zmp_analysis.analysis.pipeline", ["_solve"]), (2, "zmp_analysis.reporting", ["report"])]
    problems = _problems(fake, "io", ["zmp_analysis", "io"])
    assert len(problems) == 4, problems
