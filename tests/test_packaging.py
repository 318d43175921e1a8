"""The first hour: a licence, a citation, a version the command line reports."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import coopdiag

ROOT = Path(__file__).parents[1]


def test_licence_and_citation_agree_with_the_package() -> None:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["license"] == "BSD-3-Clause" and meta["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("BSD 3-Clause License") and "Neither the name" in text
    cff = dict(re.findall(r'(?m)^\s*-?\s*([a-z-]+): "?([^"\n]*)"?$',
                          (ROOT / "CITATION.cff").read_text()))  # flat keys; no YAML dep
    assert cff["cff-version"] == "1.2.0" and cff["license"] == "BSD-3-Clause"
    assert cff["version"] == meta["version"] == coopdiag.__version__
    assert cff["doi"] == "10.7305/automatika.2017.12.1802"
    assert "Mobile Robot Cooperation" in cff["title"]
