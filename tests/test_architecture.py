"""The import contract of docs/architecture.md: every coopdiag module imports only downward.

Every module's imports are read with :mod:`ast` (top-level, inside functions and under
``TYPE_CHECKING`` alike, and the string imports ``importlib.import_module("coopdiag.x")``
and ``__import__("coopdiag.x")``: there are no exceptions) and each imported coopdiag
module must sit in the same layer as the importer or below it. The third-party rules of
the same page (matplotlib only in ``report/``, cvxpy only in ``observers/lmi.py``, numba
only in the compiled kernels it lists) are checked the same way.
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
    "diagnosis", "simulation", "logs", "agents", "io", "report", "live", "workflows", "cli",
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


_STRING_IMPORTERS = {"import_module", "__import__"}


def _string_import(node: ast.AST) -> str | None:
    """The module of ``importlib.import_module("m")`` / ``import_module("m")`` /
    ``__import__("m")`` with a literal name, else None."""
    if not isinstance(node, ast.Call) or not node.args:
        return None
    f = node.func
    name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
    arg = node.args[0]
    if name in _STRING_IMPORTERS and isinstance(arg, ast.Constant) and isinstance(arg.value, str):
        return arg.value
    return None


def _all_imports(source: str) -> list[tuple[int, str]]:
    """(line, absolute module) of every absolute import, the string imports included."""
    out: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            out.append((node.lineno, node.module))
        elif (mod := _string_import(node)) is not None:
            out.append((node.lineno, mod))
    return out


def _imports(source: str, me: str, is_package: bool) -> list[tuple[int, str]]:
    """(line, absolute module) of every coopdiag import in the source of module ``me``."""
    tree = ast.parse(source)
    package = me if is_package else me.rsplit(".", 1)[0]
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if (mod := _string_import(node)) is not None:
            if mod.split(".")[0] == "coopdiag":
                out.append((node.lineno, mod))
        elif isinstance(node, ast.Import):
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


#: Third-party packages allowed only in some modules (docs/architecture.md, "Pure math"):
#: package -> path prefixes under src/coopdiag/ (a folder ends with "/").
ONLY_IN: dict[str, tuple[str, ...]] = {
    "matplotlib": ("report/",),
    "cvxpy": ("observers/lmi.py",),
    "numba": (
        "cooperation/solvers/", "cooperation/_flip_numba.py",
        "cooperation/_flip_numba_core.py", "cooperation/_pair_numba.py",
        "cooperation/_structure_numba.py", "cooperation/_ranging_numba.py",
        "cooperation/_loc_options.py",  # only its availability probe, numba_available
        "fusion/_ekf_steps.py", "fusion/_kernel.py", "fusion/_crlb_kernel.py",
        "logs/_observer_kernel.py",
        "simulation/_kernels.py", "simulation/_soa.py", "simulation/_soa_control.py",
        "io/logs/mcap_scan.py", "io/logs/layout.py",
    ),
}


def _third_party_violations(source: str, rel: str) -> list[str]:
    """Imports of a package of :data:`ONLY_IN` by a module outside its allowed places."""
    bad = []
    for line, mod in _all_imports(source):
        top = mod.split(".")[0]
        allowed = ONLY_IN.get(top)
        if allowed is not None and not any(rel == a or (a.endswith("/") and rel.startswith(a))
                                           for a in allowed):
            bad.append(f"line {line}: imports {mod} ({top} only in {', '.join(allowed)})")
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
        ("import importlib\nm = importlib.import_module('coopdiag.io')\n", "coopdiag.models.x", 1),
        ("from importlib import import_module\nimport_module('coopdiag.report.html')\n",
         "coopdiag.analysis.x", 1),
        ("def f():\n    return __import__('coopdiag.report')\n", "coopdiag.simulation.x", 1),
        ("import importlib\nimportlib.import_module('coopdiag.errors')\n", "coopdiag.io.x", 0),
        ("importlib.import_module(name)\n", "coopdiag.io.x", 0),  # not a literal: unseen
    ],
)
def test_the_checker_can_fail(source: str, me: str, n_bad: int) -> None:
    # the contract must see lazy, relative, root and TYPE_CHECKING imports
    assert len(_violations(source, me)) == n_bad


@pytest.mark.parametrize("path", MODULES, ids=lambda p: _module_name(p))
def test_third_party_packages_only_where_documented(path: Path) -> None:
    rel = path.relative_to(SRC).as_posix()
    bad = _third_party_violations(path.read_text(encoding="utf-8"), rel)
    assert not bad, f"{rel}:\n" + "\n".join(bad)


def test_the_documented_third_party_places_are_the_tested_ones() -> None:
    text = (SRC.parents[1] / "docs" / "architecture.md").read_text(encoding="utf-8")
    rule = text[text.index("- **Pure math**"):text.index("- **Composition**")]
    for package, places in ONLY_IN.items():
        assert f"{package} only in" in rule or f"{package} is imported only in" in rule, package
        for place in places:
            assert f"`{place}`" in rule, f"docs/architecture.md does not list {place} ({package})"


@pytest.mark.parametrize(
    ("source", "rel", "n_bad"),
    [
        ("def f():\n    import matplotlib.pyplot as plt\n", "cooperation/ranging.py", 1),
        ("def f():\n    import cvxpy as cp\n", "cooperation/ranging.py", 1),
        ("from numba import njit\n", "analysis/flips.py", 1),
        ("import importlib\nimportlib.import_module('matplotlib.pyplot')\n", "io/x.py", 1),
        ("__import__('cvxpy')\n", "observers/fafe.py", 1),
        ("import matplotlib\nfrom matplotlib import pyplot\n", "report/figures.py", 0),
        ("import cvxpy\n", "observers/lmi.py", 0),
        ("from numba import njit\n", "cooperation/solvers/dense.py", 0),
        ("from numba import njit\n", "cooperation/solvers_extra.py", 1),  # a prefix is a folder
        ("import numpy\nimport scipy.linalg\n", "models/x.py", 0),
    ],
)
def test_the_third_party_checker_can_fail(source: str, rel: str, n_bad: int) -> None:
    assert len(_third_party_violations(source, rel)) == n_bad
