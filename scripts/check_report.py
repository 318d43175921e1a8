"""Open a report.html in headless Chromium and save a screenshot, to look at it.

Usage::

    python scripts/check_report.py out/demo/report.html [--png out/demo/report.png]
        [--width 1280] [--height 4000] [--tiles 1000]

``--tiles N`` also cuts the screenshot into N-pixel-high pieces (``*_tile0.png``, ...) that
an image viewer shows at full resolution.

Chromium runs with networking features off and a throw-away profile, so the screenshot
shows what the report looks like offline. Exit status: 0 with the screenshot written,
2 on bad arguments (missing report), 1 when Chromium is missing or fails.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"


def screenshot(report: Path, png: Path, *, width: int = 1280, height: int = 4000,
               chromium: str = CHROMIUM, timeout: float = 120.0) -> Path:
    """Render ``report`` with headless Chromium into ``png``.

    Parameters
    ----------
    report : pathlib.Path
        The HTML file.
    png : pathlib.Path
        Screenshot destination.
    width, height : int
        Window size in CSS pixels.
    chromium : str
        Chromium executable.
    timeout : float
        Seconds before giving up.

    Returns
    -------
    pathlib.Path
        ``png``.

    Raises
    ------
    FileNotFoundError
        If Chromium or the report is missing.
    RuntimeError
        If Chromium fails or writes no screenshot.
    """
    if not Path(chromium).exists():
        raise FileNotFoundError(f"{chromium}: Chromium not found (apt-get install chromium)")
    report = report.resolve()
    if not report.is_file():
        raise FileNotFoundError(f"{report}: no such report")
    png = png.resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    if png.exists():
        png.unlink()
    profile = tempfile.mkdtemp(prefix="coopdiag-chromium-")
    try:
        cmd = [
            chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
            "--no-first-run", "--disable-background-networking", "--disable-component-update",
            "--disable-sync", f"--user-data-dir={profile}", "--hide-scrollbars",
            f"--screenshot={png}", f"--window-size={width},{height}", report.as_uri(),
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    finally:
        shutil.rmtree(profile, ignore_errors=True)
    if proc.returncode != 0 or not png.is_file():
        raise RuntimeError(
            f"chromium failed (status {proc.returncode}): {proc.stderr.strip()[-500:]}"
        )
    return png


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", type=Path, help="report.html to open")
    ap.add_argument("--png", type=Path, default=None, help="screenshot (default beside it)")
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=4000)
    ap.add_argument("--tiles", type=int, default=0, help="cut into tiles of this height (px)")
    args = ap.parse_args(argv)
    if not args.report.is_file():
        print(f"check_report: {args.report}: no such file", file=sys.stderr)
        return 2
    png = args.png or args.report.with_name(args.report.stem + "_screenshot.png")
    try:
        out = screenshot(args.report, png, width=args.width, height=args.height)
    except (FileNotFoundError, RuntimeError, subprocess.TimeoutExpired) as exc:
        print(f"check_report: {exc}", file=sys.stderr)
        return 1
    print(out)
    if args.tiles > 0:
        for tile in cut_tiles(out, args.tiles):
            print(tile)
    return 0


def cut_tiles(png: Path, height: int) -> list[Path]:
    """Cut ``png`` into pieces ``height`` pixels high; return their paths.

    Parameters
    ----------
    png : pathlib.Path
        The screenshot.
    height : int
        Tile height in pixels.

    Returns
    -------
    list of pathlib.Path
        ``<stem>_tile<k>.png`` beside ``png``; blank (single-colour) tiles are skipped.
    """
    from PIL import Image

    out = []
    with Image.open(png) as im:
        w, h = im.size
        for k, top in enumerate(range(0, h, height)):
            tile = im.crop((0, top, w, min(top + height, h)))
            lo, hi = tile.convert("L").getextrema()
            if lo == hi:
                continue
            p = png.with_name(f"{png.stem}_tile{k}.png")
            tile.save(p)
            out.append(p)
    return out


if __name__ == "__main__":
    sys.exit(main())
