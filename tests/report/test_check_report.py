"""scripts/check_report.py renders a report in headless Chromium (skipped without it)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from coopdiag.report.figures import figure_set, render_png
from coopdiag.report.html import render_report

CHROMIUM = Path("/usr/bin/chromium")
SCRIPT = Path(__file__).parents[2] / "scripts" / "check_report.py"


def _load_script():
    spec = importlib.util.spec_from_file_location("check_report", SCRIPT)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bad_arguments_exit_2(tmp_path: Path) -> None:
    assert _load_script().main([str(tmp_path / "missing.html")]) == 2


@pytest.mark.skipif(not CHROMIUM.exists(), reason="Chromium not installed (/usr/bin/chromium)")
def test_screenshot_of_a_report(tmp_path: Path, faulty_run) -> None:
    from PIL import Image

    spec = figure_set({"run": faulty_run})[4]  # residuals
    page = render_report(title="screenshot test", metrics=faulty_run.metrics(),
                         figures=[(spec.name, spec.title, spec.caption,
                                   render_png(spec, dpi=60))],
                         scenario_toml="[simulation]\n", seed=0, version="0")
    html = tmp_path / "report.html"
    html.write_text(page, encoding="utf-8")
    mod = _load_script()
    assert mod.main([str(html), "--png", str(tmp_path / "shot.png"), "--height", "1600",
                     "--tiles", "800"]) == 0
    with Image.open(tmp_path / "shot.png") as im:
        assert im.size == (1280, 1600)
        lo, hi = im.convert("L").getextrema()
    assert hi - lo > 100  # text and figure drawn, not a blank page
    assert (tmp_path / "shot_tile0.png").exists()
