"""The import contract of docs/architecture.md: every coopdiag module imports only downward.

Every module's imports are read with :mod:`ast` (top-level, inside functions and under
``TYPE_CHECKING`` alike, and the string imports ``importlib.import_module("coopdiag.x")``
under any alias, by keyword or relative (``import_module(".x", "coopdiag")``), and
``__import__("coopdiag.x")``: there are no exceptions) and each imported coopdiag module
must sit in the same layer as the importer or below it. The third-party rules of the same
page (no I/O, plotting, command-line or transport package in pure math, matplotlib only in
``report/``, cvxpy only in ``observers/lmi.py``, numba only in the compiled kernels it
lists) are checked the same way.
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


def _importer_aliases(tree: ast.AST) -> set[str]:
    """The names a source calls ``import_module`` / ``__import__`` by: theirs, and the
    aliases of ``from importlib import import_module as im``."""
    names = set(_STRING_IMPORTERS)
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module in ("importlib", "builtins"):
            names |= {a.asname for a in node.names if a.name in _STRING_IMPORTERS and a.asname}
    return names


def _arg(node: ast.Call, pos: int, keyword: str) -> ast.expr | None:
    if len(node.args) > pos:
        return node.args[pos]
    return next((k.value for k in node.keywords if k.arg == keyword), None)


def _string_import(node: ast.AST, importers: set[str], package: str | None = None
                   ) -> str | None:
    """The absolute module of a string import with a literal name, else None.

    ``importlib.import_module("m")``, ``import_module("m")`` under any alias, the keyword
    form ``import_module(name="m")``, the relative form ``import_module(".m", "pkg")`` (or
    ``package=__package__``, resolved against ``package``, the importer's own) and
    ``__import__("m")``.
    """
    if not isinstance(node, ast.Call):
        return None
    f = node.func
    callee = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
    if callee not in importers:
        return None
    arg = _arg(node, 0, "name")
    if not (isinstance(arg, ast.Constant) and isinstance(arg.value, str)):
        return None  # not a literal: unseen (documented)
    name = arg.value
    if not name.startswith("."):
        return name
    pkg = _arg(node, 1, "package")
    if isinstance(pkg, ast.Constant) and isinstance(pkg.value, str):
        base = pkg.value
    elif isinstance(pkg, ast.Name) and pkg.id == "__package__" and package is not None:
        base = package
    else:
        return None
    level = len(name) - len(name.lstrip("."))
    parts = base.split(".")
    parts = parts[: len(parts) - (level - 1)]
    rest = name[level:]
    return ".".join(parts + ([rest] if rest else []))


def _all_imports(source: str) -> list[tuple[int, str]]:
    """(line, absolute module) of every absolute import, the string imports included."""
    tree = ast.parse(source)
    importers = _importer_aliases(tree)
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            out.append((node.lineno, node.module))
        elif (mod := _string_import(node, importers)) is not None:
            out.append((node.lineno, mod))
    return out


def _imports(source: str, me: str, is_package: bool) -> list[tuple[int, str]]:
    """(line, absolute module) of every coopdiag import in the source of module ``me``."""
    tree = ast.parse(source)
    package = me if is_package else me.rsplit(".", 1)[0]
    importers = _importer_aliases(tree)
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if (mod := _string_import(node, importers, package)) is not None:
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
        "cooperation/solvers/", "cooperation/_flip_numba.py", "cooperation/_check_numba.py",
        "cooperation/_flip_numba_core.py", "cooperation/_pair_numba.py",
        "cooperation/_structure_numba.py", "cooperation/_ranging_numba.py",
        "cooperation/_distance.py",
        "cooperation/_loc_options.py",  # only its availability probe, numba_available
        "fusion/_ekf_steps.py", "fusion/_kernel.py", "fusion/_crlb_kernel.py",
        "logs/_observer_kernel.py",
        "simulation/_kernels.py", "simulation/_soa.py", "simulation/_soa_control.py",
        "io/logs/mcap_scan.py", "io/logs/layout.py",
    ),
}


#: The pure-math layers (docs/architecture.md, "Pure math") and the third-party packages
#: of I/O, plotting, the command line and the transport they never import.
PURE_MATH: tuple[str, ...] = (
    "models", "analysis", "cooperation", "fusion", "observers", "diagnosis",
)
NOT_IN_PURE_MATH: tuple[str, ...] = (
    "pandas", "xarray", "pyarrow", "h5netcdf", "rosbags", "mcap", "matplotlib", "typer",
    "rich", "zenoh",
)


def _third_party_violations(source: str, rel: str) -> list[str]:
    """Imports of a package of :data:`ONLY_IN` by a module outside its allowed places, and
    of a package of :data:`NOT_IN_PURE_MATH` by a pure-math module."""
    bad = []
    pure = rel.split("/")[0] in PURE_MATH
    for line, mod in _all_imports(source):
        top = mod.split(".")[0]
        if pure and top in NOT_IN_PURE_MATH:
            bad.append(f"line {line}: imports {mod} (pure math never imports {top}: "
                       "docs/architecture.md, Pure math)")
            continue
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
        ("from importlib import import_module as _im\n_im('coopdiag.io')\n",
         "coopdiag.models.x", 1),
        ("import importlib\nimportlib.import_module(name='coopdiag.io')\n",
         "coopdiag.models.x", 1),
        ("import importlib\nimportlib.import_module('.io', 'coopdiag')\n",
         "coopdiag.models.x", 1),
        ("import importlib\nimportlib.import_module('..io', package='coopdiag.models')\n",
         "coopdiag.models.x", 1),
        ("import importlib\nimportlib.import_module('..report', __package__)\n",
         "coopdiag.cooperation.x", 1),
        ("import importlib\nimportlib.import_module('.omni3', __package__)\n",
         "coopdiag.models.x", 0),
        ("from importlib import import_module as _im\n_im('.errors', 'coopdiag')\n",
         "coopdiag.models.x", 0),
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
    layers = rule[rule.index("(") + 1:rule.index(")")]
    assert tuple(w.strip(" `") for w in layers.split(",")) == PURE_MATH
    never = rule[rule.index("never imports"):rule.index(".", rule.index("never imports"))]
    assert sorted(w for w in NOT_IN_PURE_MATH if f"`{w}`" in never) == sorted(NOT_IN_PURE_MATH)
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
        *[(f"import {p}\n", f"{layer}/x.py", 1)
          for p in NOT_IN_PURE_MATH for layer in ("models", "diagnosis")],
        ("import pandas as pd\n", "cooperation/ranging.py", 1),
        ("def f():\n    from xarray import Dataset\n", "fusion/x.py", 1),
        ("from importlib import import_module as _im\n_im('rich.table')\n", "observers/x.py", 1),
        ("import importlib\nimportlib.import_module(name='zenoh')\n", "analysis/x.py", 1),
        ("import pandas\nimport xarray\n", "io/results.py", 0),
        ("import typer\nimport rich\n", "cli/x.py", 0),
        ("import zenoh\n", "live/transport.py", 0),
    ],
)
def test_the_third_party_checker_can_fail(source: str, rel: str, n_bad: int) -> None:
    assert len(_third_party_violations(source, rel)) == n_bad
