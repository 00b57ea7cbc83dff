"""Make the README's screenshots (headless Chromium, 1280 x 900) and print the commit they show.

    make demo                                  # writes demo_output/barrett.html
    python docs/img/make_screenshots.py        # -> docs/img/{demo_barrett,browse_index,browse_object}.png

The dataset browser is built into a temporary folder from data/multigraspset_mini. A PNG larger
than 200 KB is stored with a 256-colour palette.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

MAX_BYTES = 200_000
OBJECT = "mug-s0-188d427e"


def _commit() -> str:
    head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no"],
                           capture_output=True, text=True).stdout.strip()
    return head + (" (with uncommitted changes)" if dirty else "")


def _small_png(path: Path) -> None:
    from PIL import Image

    if path.stat().st_size <= MAX_BYTES:
        return
    with Image.open(path) as image:
        image.convert("RGB").quantize(256).save(path, optimize=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--demo", type=Path, default=REPO / "demo_output", help="make demo's output folder")
    parser.add_argument("--dataset", type=Path, default=REPO / "data" / "multigraspset_mini")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "img")
    args = parser.parse_args(argv)
    from graspopt.dataset.browse import build_site
    from graspopt.screenshot import coverage, read_png, screenshot

    demo = args.demo / "barrett.html"
    if not demo.is_file():
        print(f"error: {demo} not found; run `make demo` first", file=sys.stderr)
        return 2
    print(f"commit {_commit()}")
    with tempfile.TemporaryDirectory() as folder:
        site = Path(folder) / "site"
        report = build_site(args.dataset, site)
        print(f"site: {report.files} files, {report.bytes / 1e6:.1f} MB, built in {report.seconds:.0f} s")
        shots = {"demo_barrett.png": demo, "browse_index.png": site / "index.html",
                 "browse_object.png": site / "objects" / f"{OBJECT}.html"}
        for name, page in shots.items():
            path = screenshot(page, args.out / name)
            _small_png(path)
            drawn = coverage(read_png(path)).fraction
            print(f"{path.relative_to(REPO) if path.is_relative_to(REPO) else path}: {path.stat().st_size / 1024:.0f} KB, "
                  f"{100 * drawn:.1f} % of pixels not white")
    return 0


if __name__ == "__main__":
    sys.exit(main())
