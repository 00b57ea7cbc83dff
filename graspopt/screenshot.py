"""Headless Chromium: screenshots and rendered DOM of a page, and how much of a frame is drawn.

Used by the browser tests (tests/test_views.py) and to make the screenshots in docs/img:

    python -m graspopt.screenshot demo_output/barrett.html docs/img/demo_barrett.png

WebGL runs on SwiftShader (software), so no GPU is needed. Each call starts a fresh Chromium
with its own temporary profile; nothing is fetched from the network.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

WINDOW = (1280, 900)
CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--hide-scrollbars",
    "--allow-file-access-from-files",
)


class BrowserError(RuntimeError):
    """Chromium is missing or failed; the message says which and why."""


def find_chromium() -> str | None:
    """Path of a Chromium/Chrome executable ($CHROMIUM overrides), or None."""
    override = os.environ.get("CHROMIUM")
    if override:
        return override if Path(override).exists() else None
    for name in CANDIDATES:
        path = shutil.which(name)
        if path:
            return path
    return None


def _url(target: str | Path) -> str:
    text = str(target)
    if "://" in text:
        return text
    path, _, fragment = text.partition("#")
    return Path(path).resolve().as_uri() + (f"#{fragment}" if fragment else "")


def _run(args: list[str], budget_ms: int, timeout_s: float, attempts: int = 2) -> subprocess.CompletedProcess:
    """Run headless Chromium on ``args``; a run that hangs (seen rarely on a loaded machine) is
    killed after ``timeout_s`` and retried, up to ``attempts`` runs in all."""
    chromium = find_chromium()
    if chromium is None:
        raise BrowserError("Chromium not found (apt-get install chromium, or set CHROMIUM=/path)")
    for attempt in range(attempts):
        with tempfile.TemporaryDirectory(prefix="graspopt-chromium-") as profile:
            command = [chromium, *FLAGS, f"--user-data-dir={profile}", f"--virtual-time-budget={budget_ms}",
                       "--run-all-compositor-stages-before-draw", *args]
            process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                       start_new_session=True)  # its own group: a hang is killed whole
            try:
                stdout, stderr = process.communicate(timeout=timeout_s)
                result = subprocess.CompletedProcess(command, process.returncode, stdout, stderr)
                break
            except subprocess.TimeoutExpired as error:
                os.killpg(process.pid, signal.SIGKILL)
                process.communicate()
                if attempt + 1 == attempts:
                    raise BrowserError(f"Chromium timed out {attempts} times after {timeout_s:.0f} s: "
                                       f"{' '.join(args)}") from error
    if result.returncode != 0:
        raise BrowserError(f"Chromium exited {result.returncode}: {result.stderr.strip()[-500:]}")
    return result


def screenshot(target: str | Path, out_png: str | Path, window: tuple[int, int] = WINDOW,
               budget_ms: int = 8000, timeout_s: float = 60.0) -> Path:
    """Render ``target`` (a file path, optionally with '#fragment', or a URL) at ``window`` pixels
    and write the screenshot PNG to ``out_png``."""
    out_png = Path(out_png).resolve()
    out_png.parent.mkdir(parents=True, exist_ok=True)
    out_png.unlink(missing_ok=True)
    _run([f"--window-size={window[0]},{window[1]}", f"--screenshot={out_png}", _url(target)], budget_ms, timeout_s)
    if not out_png.is_file():
        raise BrowserError(f"Chromium wrote no screenshot for {target}")
    return out_png


def rendered_dom(target: str | Path, budget_ms: int = 8000, timeout_s: float = 60.0) -> str:
    """The page's DOM after its scripts ran (``--dump-dom``), as HTML text."""
    return _run([f"--window-size={WINDOW[0]},{WINDOW[1]}", "--dump-dom", _url(target)], budget_ms, timeout_s).stdout


def read_png(path: str | Path) -> np.ndarray:
    """(H, W, 3) uint8 RGB pixels of a PNG."""
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"))


@dataclass(frozen=True)
class Coverage:
    """How much of a frame is drawn: ``fraction`` of pixels differing from ``background`` by more
    than ``tolerance`` in some channel (0..255), out of ``pixels``."""

    fraction: float
    pixels: int
    background: tuple[int, int, int]
    tolerance: int


def coverage(pixels: np.ndarray, background: tuple[int, int, int] = (255, 255, 255), tolerance: int = 12,
             region: tuple[slice, slice] | None = None) -> Coverage:
    """Fraction of ``pixels`` (H, W, 3) that are not the background colour (within ``region``)."""
    pixels = np.asarray(pixels)
    if region is not None:
        pixels = pixels[region]
    difference = np.abs(pixels.astype(int) - np.asarray(background, int)).max(axis=-1)
    return Coverage(float((difference > tolerance).mean()), int(difference.size), tuple(background), tolerance)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m graspopt.screenshot",
                                     description="Screenshot a page in headless Chromium and print its drawn fraction.",
                                     epilog="example: python -m graspopt.screenshot demo_output/barrett.html shot.png")
    parser.add_argument("page", help="HTML file (optionally with #fragment) or URL")
    parser.add_argument("out", type=Path, help="output .png")
    parser.add_argument("--width", type=int, default=WINDOW[0])
    parser.add_argument("--height", type=int, default=WINDOW[1])
    args = parser.parse_args(argv)
    if "://" not in args.page and not Path(args.page.partition("#")[0]).is_file():
        print(f"error: page not found: {args.page}", file=sys.stderr)
        return 2
    try:
        path = screenshot(args.page, args.out, (args.width, args.height))
    except BrowserError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    drawn = coverage(read_png(path))
    print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KB); {100 * drawn.fraction:.2f} % of pixels differ from white")
    return 0


if __name__ == "__main__":
    sys.exit(main())
