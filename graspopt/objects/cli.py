"""Command line for the object library: list categories, export library objects, import meshes."""

from __future__ import annotations

import argparse
import json
import logging
import sys

from graspopt.cli import check_output_path, positive_float, run_main
from graspopt.objects.importer import import_mesh
from graspopt.objects.instance import ObjectError, export_object
from graspopt.objects.library import category_info, list_categories, make_object

EXAMPLES = """examples:
  python -m graspopt.objects --json
  python -m graspopt.objects --export mug --seed 3 --out /tmp/mug3
  python -m graspopt.objects --import scan.stl --scale 0.001 --out /tmp/scan
  python -m graspopt.objects --import body.obj --part-file handle=handle.obj --out /tmp/mug
"""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m graspopt.objects", epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="List the procedural object categories, export a library object, or import "
                    "a mesh (part labels + COACD convex pieces). Output is in frame O: z up, "
                    "origin at the bounding-box centre, metres.")
    action = parser.add_mutually_exclusive_group(required=True)
    action.add_argument("--json", action="store_true",
                        help="print categories with parts and dimension ranges as JSON")
    action.add_argument("--export", metavar="CATEGORY", choices=list_categories(),
                        help="export a library object (one of the categories --json lists)")
    action.add_argument("--import", dest="import_path", metavar="PATH", nargs="?", const="",
                        help="import a mesh file (OBJ/STL/PLY/GLB); may be omitted when "
                             "--part-file gives all parts")
    parser.add_argument("--seed", type=int, default=0, help="library seed (default 0)")
    parser.add_argument("--out", metavar="DIR", help="output folder for --export / --import")
    parser.add_argument("--scale", type=positive_float, help="multiply mesh coordinates (0.001 for mm)")
    parser.add_argument("--part-file", action="append", default=[], metavar="NAME=PATH",
                        help="one closed mesh per part (repeatable)")
    parser.add_argument("--face-labels", metavar="PATH",
                        help=".npy/.json with one part label per face of PATH")
    parser.add_argument("--coacd-threshold", type=positive_float, default=0.05,
                        help="COACD concavity threshold (default 0.05; 0.01 finer and slower)")
    parser.add_argument("--cache-dir", help="COACD cache folder (default $GRASPOPT_CACHE/coacd "
                                            "or ~/.cache/graspopt/coacd)")
    parser.add_argument("--repair", action="store_true", help="try to fill holes in open meshes")
    parser.add_argument("--allow-disconnected", action="store_true",
                        help="import a mesh whose solids do not touch (refused by default: they would be "
                             "simulated as one rigid body)")
    parser.add_argument("--density", type=positive_float, default=500.0,
                        help="density of an imported mesh, kg/m^3 (default 500)")
    parser.add_argument("-v", "--verbose", action="store_true", help="log COACD timings")
    return parser


def _part_files(entries: list[str]) -> dict[str, str]:
    parts = {}
    for entry in entries:
        name, sep, path = entry.partition("=")
        if not sep or not name or not path:
            raise ObjectError(f"--part-file expects NAME=PATH, got {entry!r}")
        parts[name] = path
    return parts


def _run(args) -> None:
    if args.json:
        print(json.dumps(category_info(), indent=1))
        return
    if not args.out:
        raise ObjectError("--out DIR is required with --export and --import")
    check_output_path(args.out, "dir")
    if args.export:
        obj = make_object(args.export, args.seed)
    else:
        obj = import_mesh(args.import_path or None, scale=args.scale,
                          part_files=_part_files(args.part_file) or None,
                          face_labels=args.face_labels, coacd_threshold=args.coacd_threshold,
                          cache_dir=args.cache_dir, repair=args.repair,
                          density_kg_m3=args.density, allow_disconnected=args.allow_disconnected)
    written = export_object(obj, args.out)
    print(f"{obj.object_id}: parts {list(obj.part_names)}, {len(obj.convex_pieces)} convex pieces, "
          f"mass {obj.mass_kg:.3f} kg -> {written['meta'].parent}")


@run_main
def main(argv=None) -> int:
    """Entry point; returns the exit code (2 with a one-line message for user errors)."""
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(name)s: %(message)s")
    try:
        _run(args)
    except ObjectError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0
