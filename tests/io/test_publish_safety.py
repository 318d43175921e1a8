"""Which existing folders an output set may replace (review of issue 12: data loss)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from coopdiag.errors import ArgumentError, IntegrityError
from coopdiag.io.atomic import OutputTransaction, atomic_write_text, publish
from coopdiag.io.manifest import MANIFEST
from coopdiag.report.figures import figure_set
from coopdiag.report.output import DEMO_OUTPUT_FILES, RUN_OUTPUT_FILES

NAMES = ("results.nc", "metrics.json", "report.html", "tracking.png")


def _tree(root: Path, files: dict[str, str]) -> None:
    root.mkdir()
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)


def _files(root: Path) -> list[str]:
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*"))


@pytest.mark.parametrize(("files", "shown"), [
    # a photo folder: PNGs, also in a subfolder, even a text file named *.png
    ({"holiday.png": "x", "2019/beach.png": "x", "2019/notes.png": "user data"},
     ["2019/", "holiday.png"]),
    ({"2019/tracking.png": "x"}, ["2019/"]),  # a known name, but not at top level
    ({"keep/me/.keep": ""}, ["keep/"]),
    ({"manifest.json": json.dumps({"name": "my web app", "start_url": "/"}),
      "report.html": "<html>mine</html>"}, ["manifest.json"]),
    ({"manifest.json": "{trunc", "metrics.json": "{}"}, ["manifest.json"]),
])
def test_folders_coopdiag_did_not_write_are_refused(tmp_path: Path, files: dict[str, str],
                                                    shown: list[str]) -> None:
    target = tmp_path / "out"
    _tree(target, files)
    before = _files(target)
    with pytest.raises(IntegrityError, match="coopdiag did not write") as info:
        publish(target, lambda path: atomic_write_text(path("metrics.json"), "{}"),
                command=["coopdiag"], version="0", replaceable=NAMES)
    for s in shown:
        assert s in str(info.value)
    assert _files(target) == before
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no staging left either


def test_only_empty_subfolders_are_refused(tmp_path: Path) -> None:
    (tmp_path / "out" / "keep" / "me").mkdir(parents=True)
    with pytest.raises(IntegrityError, match=r"keep/"):
        OutputTransaction(tmp_path / "out", replaceable=NAMES).open()
    assert (tmp_path / "out" / "keep" / "me").is_dir()


def test_a_symlink_or_unknown_name_without_manifest_is_refused(tmp_path: Path) -> None:
    target = tmp_path / "out"
    _tree(target, {"metrics.json": "{}"})
    (tmp_path / "elsewhere.txt").write_text("mine")
    (target / "report.html").symlink_to(tmp_path / "elsewhere.txt")
    with pytest.raises(IntegrityError, match=r"report.html"):
        OutputTransaction(target, replaceable=NAMES).check_replaceable()


def test_exact_legacy_names_are_replaced(tmp_path: Path) -> None:
    target = tmp_path / "out"
    _tree(target, {"metrics.json": "old", "tracking.png": "old"})
    publish(target, lambda path: atomic_write_text(path("metrics.json"), "{}"),
            command=["coopdiag"], version="0", replaceable=NAMES)
    assert _files(target) == [MANIFEST, "metrics.json"]


def test_a_coopdiag_manifest_covers_only_its_unchanged_files(tmp_path: Path) -> None:
    target = tmp_path / "out"

    def stage(path):
        atomic_write_text(path("metrics.json"), "{}")
        atomic_write_text(path("fig/a.png"), "png")

    publish(target, stage, command=["coopdiag"], version="0")
    publish(target, stage, command=["coopdiag"], version="0")  # its own set: replaced
    (target / "fig" / "mine.txt").write_text("user")
    with pytest.raises(IntegrityError, match=r"fig/mine.txt"):
        OutputTransaction(target).check_replaceable()
    (target / "fig" / "mine.txt").unlink()
    (target / "metrics.json").write_text("my thesis")  # listed, but not what coopdiag wrote
    with pytest.raises(IntegrityError, match=r"metrics.json \(changed"):
        OutputTransaction(target).check_replaceable()
    (target / "metrics.json").write_text("{}")
    (target / "empty").mkdir()
    with pytest.raises(IntegrityError, match=r"empty/"):
        OutputTransaction(target).check_replaceable()


def test_the_scan_is_bounded_and_the_root_is_refused(tmp_path: Path) -> None:
    target = tmp_path / "out"
    _tree(target, dict.fromkeys(NAMES, "old"))
    OutputTransaction(target, replaceable=NAMES).check_replaceable()  # 4 entries: fine
    OutputTransaction(target, replaceable=NAMES, scan_limit=4).check_replaceable()
    with pytest.raises(IntegrityError, match="more than 3 entries"):
        OutputTransaction(target, replaceable=NAMES, scan_limit=3).check_replaceable()
    with pytest.raises(ArgumentError, match=r"^scan_limit: expected an integer >= 1"):
        OutputTransaction(target, scan_limit=0)
    with pytest.raises(IntegrityError, match="root of the file system"):
        OutputTransaction(Path("/"), replaceable=NAMES).check_replaceable()


def test_unreadable_folder_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import coopdiag.io.output_transaction as atomic

    target = tmp_path / "out"
    _tree(target, {"metrics.json": "{}"})

    def denied(path):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(atomic.os, "scandir", denied)
    with pytest.raises(IntegrityError, match="cannot be read"):
        OutputTransaction(target, replaceable=NAMES).check_replaceable()


def test_the_known_names_are_the_figures_coopdiag_writes() -> None:
    one = {f"{s.name}.png" for s in figure_set({"": object()})}
    demo = {f"{s.name}.png" for s in figure_set(dict.fromkeys(
        ("nominal", "faulty", "faulty_ftc"), object()))}
    assert one == {n for n in RUN_OUTPUT_FILES if n.endswith(".png")}
    assert demo == {n for n in DEMO_OUTPUT_FILES if n.endswith(".png")}


def test_a_symlinked_target_is_refused(tmp_path: Path) -> None:
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to("real")
    with pytest.raises(IntegrityError, match="symbolic link"):
        publish(tmp_path / "link", lambda path: atomic_write_text(path("metrics.json"), "{}"),
                command=["coopdiag"], version="0", replaceable=NAMES)
    assert (tmp_path / "link").is_symlink() and sorted(p.name for p in tmp_path.iterdir()) == [
        "link", "real"]
