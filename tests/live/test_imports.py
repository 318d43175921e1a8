"""`import coopdiag` (and the CLI) must not import zenoh: it is the [live] extra."""

from __future__ import annotations

import subprocess
import sys


def test_no_zenoh_on_import() -> None:
    mods = ("coopdiag", "coopdiag.cli", "coopdiag.cli_live", "coopdiag.live.wire")
    code = (f"import sys\nfor m in {mods!r}:\n    __import__(m)\n"
            "    print(m, 'zenoh' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True)
    assert out.stdout.split() == [w for m in mods for w in (m, "False")]
