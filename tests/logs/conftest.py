"""Fixtures of the log tests: a synthetic recorded team and its diagnosis (built once)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest


def load_synth() -> ModuleType:
    """The ``synth`` helper module beside this file (tests are not a package)."""
    name = "coopdiag_tests_logs_synth"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name("synth.py"))
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="session")
def synth() -> ModuleType:
    return load_synth()


@pytest.fixture(scope="session")
def faulty(synth: ModuleType) -> tuple[Any, Any, Any, Any]:
    """(log, team, fusion, diagnosis) of the synthetic team with beta's vx deficit."""
    from coopdiag.logs.pipeline import diagnose_log

    log, team, fusion = synth.synthetic_log(duration=20.0, fault_at=13.0)
    return log, team, fusion, diagnose_log(log, team, fusion)
