"""`import coopdiag` (and the CLI) must not import zenoh: it is the [live] extra."""

from __future__ import annotations

import subprocess
import sys

import pytest


@pytest.mark.parametrize("module", ["coopdiag", "coopdiag.cli", "coopdiag.live.wire"])
def test_no_zenoh_on_import(module: str) -> None:
    code = f"import sys, {module}; print('zenoh' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True)
    assert out.stdout.strip() == "False"
