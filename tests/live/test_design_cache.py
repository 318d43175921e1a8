"""The on-disk cache of observer designs: same matrices as design_for, never trusted blindly."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np
import pytest

from coopdiag.live import design_cache
from coopdiag.logs.pipeline import design_for
from coopdiag.logs.signals import model_for
from coopdiag.logs.team import TeamConfig
from coopdiag.observers.online import online_form

TEAM = TeamConfig.model_validate({
    "robots": [{"name": "r0", "id": 1, "model": "omni3"}],
    "beacons": [{"id": 101, "x": 0.0, "y": 0.0}],
})
MODEL = model_for("omni3")


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("COOPDIAG_CACHE_DIR", str(tmp_path))
    return tmp_path / "designs"


def _same_as_design_for(got: tuple[object, np.ndarray]) -> None:
    design, Psi = design_for(MODEL, TEAM)
    a, b = online_form(got[0]), online_form(design)  # type: ignore[arg-type]
    for name in design_cache._MATRICES:
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            np.testing.assert_array_equal(x, y, err_msg=name)
    assert (a.sigma, a.kappa, a.phi_output, a.phidot_output) == \
        (b.sigma, b.kappa, b.phi_output, b.phidot_output)
    np.testing.assert_array_equal(got[1], Psi)


def _file(cache: Path) -> Path:
    (path,) = cache.glob("*.npz")
    return path


def test_built_then_loaded_is_design_for(cache: Path) -> None:
    _same_as_design_for(design_cache.load_or_build(MODEL, TEAM))  # built, stored
    path = _file(cache)
    assert path.name == design_cache.design_key(MODEL, TEAM) + ".npz"
    got = design_cache.load_or_build(MODEL, TEAM)  # loaded
    assert type(got[0]).__name__ == "FormDesign"
    _same_as_design_for(got)


def _truncate(b: bytes) -> bytes:
    return b[: len(b) // 2]


def _flip_in_array(b: bytes) -> bytes:
    """Change one stored number, leaving the zip file valid."""
    z = np.load(io.BytesIO(b), allow_pickle=False)
    arrays = {k: z[k] for k in z.files}
    arrays["M"] = arrays["M"].copy()
    arrays["M"][0, 0] += 1e-9
    out = io.BytesIO()
    np.savez(out, **arrays)
    return out.getvalue()


def _foreign_key(b: bytes) -> bytes:
    z = np.load(io.BytesIO(b), allow_pickle=False)
    arrays = {k: z[k] for k in z.files}
    arrays["key"] = np.array("0" * 64)
    out = io.BytesIO()
    np.savez(out, **arrays)
    return out.getvalue()


def _pickled(b: bytes) -> bytes:
    out = io.BytesIO()
    np.savez(out, M=np.array([{"evil": 1}], dtype=object))
    return out.getvalue()


def _not_a_zip(b: bytes) -> bytes:
    return b"\x00" * 100


@pytest.mark.parametrize("damage", [_truncate, _flip_in_array, _foreign_key, _pickled,
                                    _not_a_zip])
def test_a_damaged_or_foreign_file_is_ignored_and_rebuilt(cache: Path, damage: object) -> None:
    design_cache.load_or_build(MODEL, TEAM)
    path = _file(cache)
    path.write_bytes(damage(path.read_bytes()))  # type: ignore[operator]
    said: list[str] = []
    got = design_cache.load_or_build(MODEL, TEAM, say=said.append)
    assert len(said) == 1 and "ignored" in said[0] and str(path) in said[0]
    _same_as_design_for(got)  # designed again, not read from the damaged file
    assert zipfile.is_zipfile(path)
    said.clear()
    _same_as_design_for(design_cache.load_or_build(MODEL, TEAM, say=said.append))
    assert said == []  # the rewritten file is valid


def test_the_key_follows_the_observer_table_and_off_disables(cache: Path,
                                                             monkeypatch: pytest.MonkeyPatch
                                                             ) -> None:
    other = TeamConfig.model_validate({**TEAM.model_dump(mode="python"),
                                       "observer": {**TEAM.observer.model_dump(mode="python"),
                                                    "decay": TEAM.observer.decay + 0.5}})
    assert design_cache.design_key(MODEL, other) != design_cache.design_key(MODEL, TEAM)
    monkeypatch.setenv("COOPDIAG_CACHE_DIR", "off")
    assert design_cache.cache_dir() is None
    _same_as_design_for(design_cache.load_or_build(MODEL, TEAM))
    assert not cache.exists()


def test_the_key_follows_the_source_of_the_models_own_module(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # a model class defined outside the listed modules (a registered kind of a user's
    # package): editing its module changes the key (review 11b F6)
    import importlib
    import sys

    pkg = tmp_path / "mymodels.py"
    pkg.write_text("from coopdiag.models.omni3 import Omni3\n\n"
                   "class MyOmni(Omni3):\n    pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = importlib.import_module("mymodels")
    try:
        model = mod.MyOmni()
        k1 = design_cache.design_key(model, TEAM)
        pkg.write_text(pkg.read_text() + "\n# edited\n")
        assert design_cache.design_key(model, TEAM) != k1
    finally:
        sys.modules.pop("mymodels", None)
