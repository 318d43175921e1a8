"""`import coopdiag` (and the CLI) must not import zenoh: it is the [live] extra.

The fast test reads the sources: no module of the package imports zenoh at module level
(outside a function), so importing any of them cannot load it. The slow one imports the
package in a fresh interpreter (8-10 s on the loaded machine) and looks.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import coopdiag

SRC = Path(coopdiag.__file__).resolve().parent


def _top_level_zenoh(tree: ast.Module) -> list[int]:
    """Lines of imports of zenoh outside any function body (module, class, if/try)."""
    hits: list[int] = []

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
                continue
            names = [a.name for a in child.names] if isinstance(child, ast.Import) else \
                [child.module or ""] if isinstance(child, ast.ImportFrom) else []
            if any(n.split(".")[0] == "zenoh" for n in names):
                hits.append(child.lineno)
            visit(child)

    visit(tree)
    return hits


def test_no_module_imports_zenoh_at_import_time() -> None:
    files = sorted(SRC.rglob("*.py"))
    assert len(files) > 50
    bad = {str(f.relative_to(SRC)): lines for f in files
           if (lines := _top_level_zenoh(ast.parse(f.read_text("utf-8"))))}
    assert bad == {}
    # the check finds what it looks for
    assert _top_level_zenoh(ast.parse("import os\ntry:\n    import zenoh.handlers\n"
                                      "except ImportError:\n    pass\n")) == [3]
    assert _top_level_zenoh(ast.parse("def f():\n    import zenoh\n")) == []


@pytest.mark.slow
def test_no_zenoh_on_import() -> None:
    mods = ("coopdiag", "coopdiag.cli", "coopdiag.cli_live", "coopdiag.live.wire")
    code = (f"import sys\nfor m in {mods!r}:\n    __import__(m)\n"
            "    print(m, 'zenoh' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True)
    assert out.stdout.split() == [w for m in mods for w in (m, "False")]
