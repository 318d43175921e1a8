"""The import contract of docs/architecture.md: every coopdiag module imports only downward.

Every module's imports are read with :mod:`ast` (top-level, inside functions and under
``TYPE_CHECKING`` alike: there are no exceptions) and each imported coopdiag module must
sit in the same layer as the importer or below it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "coopdiag"

#: The layers, foundation first (docs/architecture.md). ``agents`` and ``live`` are packages
#: other work adds; listed so that they land in their place.
LAYERS: tuple[str, ...] = (
    "errors", "_validation", "models", "analysis", "cooperation", "fusion", "observers",
    "diagnosis", "simulation", "logs", "agents", "io", "report", "live", "cli",
)
#: Top-level modules that belong to a layer under another name.
ALIASES = {"_version": "errors", "_cli_guards": "cli", "__main__": "cli", "cli_live": "cli"}
RANK = {name: i for i, name in enumerate(LAYERS)}


def _layer(module: str) -> str | None:
    """The layer of a dotted coopdiag module name; None for the package root."""
    parts = module.split(".")
    if parts[0] != "coopdiag":
        raise ValueError(module)
    if len(parts) == 1:
        return None
    return ALIASES.get(parts[1], parts[1])


def _is_top(name: str) -> bool:
    return name in RANK or name in ALIASES


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(source: str, me: str, is_package: bool) -> list[tuple[int, str]]:
    """(line, absolute module) of every coopdiag import in the source of module ``me``."""
    tree = ast.parse(source)
    package = me if is_package else me.rsplit(".", 1)[0]
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "coopdiag"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "coopdiag":
                continue
            if mod == "coopdiag":  # "from coopdiag import models" names a subpackage
                out += [(node.lineno, f"coopdiag.{a.name}" if _is_top(a.name) else mod)
                        for a in node.names]
            else:
                out.append((node.lineno, mod))
    return out


def _violations(source: str, me: str, is_package: bool = False) -> list[str]:
    layer = _layer(me)
    assert layer is not None
    bad = []
    for line, mod in _imports(source, me, is_package):
        other = _layer(mod)
        if other is None:
            bad.append(f"line {line}: imports the package root coopdiag (import the module)")
        elif RANK[other] > RANK[layer]:
            bad.append(f"line {line}: {layer} imports {mod} ({other} is above {layer})")
    return bad


MODULES = sorted(p for p in SRC.rglob("*.py") if p != SRC / "__init__.py")


def test_every_top_level_name_has_a_layer() -> None:
    names = {ALIASES.get(p.stem, p.stem) for p in SRC.glob("*.py") if p.stem != "__init__"}
    names |= {p.name for p in SRC.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert names - set(LAYERS) == set(), "add the new package to LAYERS and docs/architecture.md"


def test_the_documented_order_is_the_tested_one() -> None:
    text = (SRC.parents[1] / "docs" / "architecture.md").read_text(encoding="utf-8")
    chain = text.split("```", 2)[1]
    documented = [w.strip() for w in chain.replace("\n", " ").split("←") if w.strip()]
    assert tuple(documented) == LAYERS


@pytest.mark.parametrize("path", MODULES, ids=lambda p: _module_name(p))
def test_imports_flow_downward(path: Path) -> None:
    me = _module_name(path)
    bad = _violations(path.read_text(encoding="utf-8"), me, path.name == "__init__.py")
    assert not bad, f"{me}:\n" + "\n".join(bad)


@pytest.mark.parametrize(
    ("source", "me", "n_bad"),
    [
        ("def f():\n    from coopdiag.analysis import observability\n", "coopdiag.models.x", 1),
        ("from ..analysis import observability\n", "coopdiag.models.x", 1),
        ("from . import omni3\nfrom .. import errors\n", "coopdiag.models.x", 0),
        ("import coopdiag.cli\n", "coopdiag.report.x", 1),
        ("from coopdiag import Omni3\n", "coopdiag.io.x", 1),
        ("from coopdiag import models\n", "coopdiag.io.x", 0),
        ("if TYPE_CHECKING:\n    from coopdiag.live import x\n", "coopdiag.io.x", 1),
    ],
)
def test_the_checker_can_fail(source: str, me: str, n_bad: int) -> None:
    # the contract must see lazy, relative, root and TYPE_CHECKING imports
    assert len(_violations(source, me)) == n_bad
