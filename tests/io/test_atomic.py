"""Atomic writes and all-or-nothing output directories."""

from __future__ import annotations

import hashlib
import os
import socket
from pathlib import Path

import pytest

from coopdiag.errors import IntegrityError
from coopdiag.io.atomic import (
    OutputTransaction,
    atomic_path,
    atomic_write_bytes,
    atomic_write_text,
    publish,
)
from coopdiag.io.manifest import MANIFEST, verify_manifest


def _umask() -> int:
    u = os.umask(0)
    os.umask(u)
    return u


def _listing(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def test_atomic_write_text_writes_and_leaves_no_temp(tmp_path: Path) -> None:
    p = atomic_write_text(tmp_path / "a.txt", "héllo\n")
    assert p.read_text(encoding="utf-8") == "héllo\n"
    assert _listing(tmp_path) == ["a.txt"]
    assert (p.stat().st_mode & 0o777) == (0o666 & ~_umask())


def test_atomic_write_replaces_existing(tmp_path: Path) -> None:
    p = tmp_path / "a.bin"
    p.write_bytes(b"old")
    atomic_write_bytes(p, b"new")
    assert p.read_bytes() == b"new"


def test_atomic_path_failure_keeps_old_content(tmp_path: Path) -> None:
    p = tmp_path / "a.txt"
    p.write_text("old")
    with pytest.raises(RuntimeError, match="boom"), atomic_path(p) as tmp:
        tmp.write_text("half-writ")
        raise RuntimeError("boom")
    assert p.read_text() == "old"
    assert _listing(tmp_path) == ["a.txt"]


def test_atomic_path_refuses_missing_directory_and_directory_target(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="does not exist"):
        atomic_write_text(tmp_path / "nope" / "a.txt", "x")
    with pytest.raises(IsADirectoryError):
        atomic_write_text(tmp_path, "x")
    with pytest.raises(TypeError, match="expected bytes"):
        atomic_write_bytes(tmp_path / "a", "not bytes")  # type: ignore[arg-type]


def test_transaction_creates_new_target_with_parents(tmp_path: Path) -> None:
    target = tmp_path / "deep" / "er" / "out"
    with OutputTransaction(target) as tx:
        atomic_write_text(tx.path("metrics.json"), "{}")
        atomic_write_text(tx.path("figs/a.png"), "png")
        assert not target.exists()  # nothing visible before the commit
    assert _listing(target) == ["figs", "figs/a.png", "metrics.json"]
    assert _listing(tmp_path) == [
        "deep", "deep/er", "deep/er/out", "deep/er/out/figs", "deep/er/out/figs/a.png",
        "deep/er/out/metrics.json",
    ]
    assert (target.stat().st_mode & 0o777) == (0o777 & ~_umask())


def test_transaction_failure_midway_leaves_nothing(tmp_path: Path) -> None:
    target = tmp_path / "new" / "out"
    with pytest.raises(RuntimeError, match="injected"), OutputTransaction(target) as tx:
        atomic_write_text(tx.path("results.nc"), "data")
        atomic_write_text(tx.path("metrics.json"), "{}")
        raise RuntimeError("injected failure between two files")
    assert _listing(tmp_path) == []  # not even the parent it created


def test_transaction_failure_keeps_existing_target_untouched(tmp_path: Path) -> None:
    target = tmp_path / "out"
    target.mkdir()
    (target / "metrics.json").write_text("old")
    (target / "old_figure.png").write_text("png of an older set")
    legacy = ("old_figure.png", "metrics.json", "report.html")
    with pytest.raises(RuntimeError), OutputTransaction(target, replaceable=legacy) as tx:
        atomic_write_text(tx.path("metrics.json"), "new")
        raise RuntimeError("fail")
    assert (target / "metrics.json").read_text() == "old"
    assert _listing(tmp_path) == ["out", "out/metrics.json", "out/old_figure.png"]
    # published as a whole: the older set's files the new one does not make are gone
    with OutputTransaction(target, replaceable=legacy) as tx:
        atomic_write_text(tx.path("metrics.json"), "new")
        atomic_write_text(tx.path("report.html"), "<html>")
    assert (target / "metrics.json").read_text() == "new"
    assert _listing(tmp_path) == ["out", "out/metrics.json", "out/report.html"]


def test_files_coopdiag_did_not_write_are_never_replaced(tmp_path: Path) -> None:
    target = tmp_path / "out"
    target.mkdir()
    (target / "thesis.tex").write_text("user file")
    with pytest.raises(IntegrityError, match=r"files coopdiag did not write \(thesis.tex"):
        OutputTransaction(target, replaceable=("a.png",)).open()
    assert _listing(tmp_path) == ["out", "out/thesis.tex"]


def test_publish_writes_a_manifest_and_replaces_the_listed_set(tmp_path: Path) -> None:
    target = tmp_path / "out"

    def first(path):
        atomic_write_text(path("a.json"), "{}")
        atomic_write_bytes(path("fig/b.png"), b"\x89PNG")

    files = publish(target, first, command=["coopdiag", "run", "x.toml"], version="9.9")
    assert files == ("a.json", "fig/b.png", MANIFEST)
    m = verify_manifest(target)
    assert m["command"] == ["coopdiag", "run", "x.toml"] and m["version"] == "9.9"
    assert m["files"]["fig/b.png"] == {"size": 4, "sha256": hashlib.sha256(b"\x89PNG").hexdigest()}
    publish(target, lambda path: atomic_write_text(path("c.json"), "[]"), command=["again"],
            version="9.9")  # no pattern needed: the manifest says what the old set was
    assert _listing(tmp_path) == ["out", "out/c.json", f"out/{MANIFEST}"]
    (target / "c.json").write_text("[1]")
    with pytest.raises(IntegrityError, match=r"c.json: does not match its manifest.*`again`"):
        verify_manifest(target)


def _dead_pid() -> int:
    return 2**31 - 2  # above any pid_max: os.kill says no such process


def test_stale_staging_is_removed_and_a_set_lost_mid_swap_restored(tmp_path: Path) -> None:
    host = socket.gethostname()
    stale = tmp_path / f".out.coopdiag-stage-{_dead_pid()}@{host}-0123456789ab"
    stale.mkdir()
    (stale / "metrics.json").write_text("half")
    live = tmp_path / f".out.coopdiag-stage-{os.getpid()}@{host}-0123456789ac"
    live.mkdir()
    aside = tmp_path / f".out.coopdiag-old-{_dead_pid()}@{host}-0123456789ad"
    aside.mkdir()
    (aside / "report.html").write_text("the previous set")
    with OutputTransaction(tmp_path / "out", replaceable=("report.html",)) as tx:
        atomic_write_text(tx.path("report.html"), "new")
        # the crash between "target aside" and "staging in": the old set came back first
        assert (tmp_path / "out" / "report.html").read_text() == "the previous set"
    assert not stale.exists() and live.is_dir()  # a live writer's staging stays
    assert (tmp_path / "out" / "report.html").read_text() == "new"
    assert _listing(tmp_path) == [live.name, "out", "out/report.html"]


def test_transaction_refuses_file_target_and_escaping_names(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(NotADirectoryError, match="a file of that name exists"):
        OutputTransaction(f).open()
    tx = OutputTransaction(tmp_path / "out")
    with pytest.raises(RuntimeError, match="not open"):
        _ = tx.staging
    with tx:
        for bad in ("../x", "/etc/x", ""):
            with pytest.raises(ValueError, match="relative path"):
                tx.path(bad)
    assert _listing(tmp_path) == ["file", "out"]


def test_the_current_directory_is_never_an_output_set(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    for target in (".", str(tmp_path)):
        with pytest.raises(IntegrityError, match="the current directory"):
            OutputTransaction(target).open()
    assert _listing(tmp_path) == []
