"""Command line of the dataset: build, stats (+ re-verification), export, import, browse (static site)."""

from __future__ import annotations

import argparse
import io
import logging
import sys
from pathlib import Path

import numpy as np

from graspopt.cli import check_output_path, non_negative_int, read_config, run_main
from graspopt.dataset.splits import SPLITS

EXAMPLES = """examples:
  python -m graspopt.dataset build --config configs/multigraspset_mini.yaml --out data/multigraspset_mini
  python -m graspopt.dataset build --grasps out/mini/grasps.jsonl --out data/multigraspset_mini --seed 0
  python -m graspopt.dataset stats --dataset data/multigraspset_mini --reverify 20 --seed 0
  python -m graspopt.dataset export --format dexgraspnet --dataset data/multigraspset_mini --hand allegro --out allegro.npy
  python -m graspopt.dataset browse --dataset data/multigraspset_mini --out site/
  python -m graspopt.dataset import --format cgn-4x4 --object can --in poses.npz --out grasps.jsonl
"""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m graspopt.dataset",
        description="Build, inspect and export the Multi-GraspSet dataset (Parquet + card) from verified grasps.",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    build = commands.add_parser("build", help="grasps.jsonl -> annotated, split Parquet dataset with a card",
                                epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    build.add_argument("--grasps", type=Path, help="verified grasp records (JSONL), e.g. BUILD/grasps.jsonl")
    build.add_argument("--config", type=Path, help="a synthesize config; its `out:` folder holds grasps.jsonl")
    build.add_argument("--out", type=Path, help="dataset folder (default with --config: the parent of `out:`)")
    build.add_argument("--seed", type=int, default=0, help="seed of the object split and conversations")
    build.add_argument("--name", help="pretty name in the card (default: the folder name)")
    stats = commands.add_parser("stats", help="print the statistics table; optionally re-verify a sample")
    stats.add_argument("--dataset", type=Path, required=True)
    stats.add_argument("--reverify", type=non_negative_int, default=0, metavar="N", help="re-verify N sampled grasps")
    stats.add_argument("--seed", type=int, default=0, help="seed of the re-verification sample")
    stats.add_argument("--penetration", action="store_true",
                       help="re-measure every stored grasp's two-sided penetration (hand in object, object in "
                            "hand) and print its distribution per hand; exit 1 if any exceeds the 0.1 cm limit")
    export = commands.add_parser("export", help="write one hand's grasps as .npy (DexGraspNet dicts or 4x4 X_OH)")
    export.add_argument("--format", choices=("dexgraspnet", "matrix", *CONVENTION_FORMATS), required=True,
                        help="cgn-4x4 writes an .npz of Contact-GraspNet Panda poses X_OG and widths (m)")
    export.add_argument("--dataset", type=Path, required=True)
    export.add_argument("--hand", required=True)
    export.add_argument("--split", choices=SPLITS, help="only this split (default: all)")
    export.add_argument("--out", type=Path, required=True, help="output .npy (.npz for cgn-4x4)")
    browse = commands.add_parser("browse", help="write a static site to look at the dataset (index + a page per object)")
    browse.add_argument("--dataset", type=Path, required=True)
    browse.add_argument("--out", type=Path, required=True, help="site folder (replaced as a whole)")
    browse.add_argument("--name", help="title of the index (default: the dataset folder's name)")
    browse.add_argument("--object", action="append", dest="objects", metavar="ID",
                        help="only this object (repeatable; default: every object)")
    _add_import_parser(commands)
    return parser


# --- import (other conventions -> grasp records; see docs/conventions.md) ---------------------
CONVENTION_FORMATS = ("cgn-4x4",)  # <convention name>-4x4, see graspopt.conventions
IMPORT_EXAMPLES = """examples:
  python -m graspopt.dataset import --format cgn-4x4 --object can --in poses.npz --out grasps.jsonl
  python -m graspopt.dataset import --format cgn-4x4 --object can --in pred.npy --width 0.06 --frame X_OC.npy --out g.jsonl
  python -m graspopt.dataset import --format matrix --hand allegro --object mug --in X_OH.npy --out grasps.jsonl
  python -m graspopt.dataset import --format dexgraspnet --hand allegro --in allegro.npy --out grasps.jsonl
"""


def _add_import_parser(commands) -> None:
    parser = commands.add_parser(
        "import", help="other conventions' grasps (.npy/.npz) -> grasp records (JSONL) for verify and refine",
        epilog=IMPORT_EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--format", choices=("dexgraspnet", "matrix", *CONVENTION_FORMATS), required=True,
                        help="cgn-4x4: Contact-GraspNet/ACRONYM Panda poses X_OG (approach z, closing x); "
                             "matrix: X_OH in the project's hand frame; dexgraspnet: qpos dicts")
    parser.add_argument("--in", dest="input", type=Path, required=True,
                        help=".npy of (N, 4, 4) poses, .npz with 'poses' [+ 'widths'], or .npy of dicts (dexgraspnet)")
    parser.add_argument("--out", type=Path, required=True, help="output grasp records (JSONL)")
    parser.add_argument("--object", help="library id, category or mesh path (dexgraspnet default: object_code)")
    parser.add_argument("--scale", type=float, help="scale of a mesh --object")
    parser.add_argument("--hand", help="the hand (required for matrix and dexgraspnet; cgn-4x4 is the panda)")
    parser.add_argument("--width", type=float, help="cgn-4x4: opening between the pads (m) for every pose, "
                        "overriding the file's widths (default without widths: fully open)")
    parser.add_argument("--frame", type=Path, help="a 4x4 .npy X_OF: the poses are in frame F (e.g. a camera)")


def _import(args) -> int:
    from graspopt import conventions, hands
    from graspopt.dataset import convert
    from graspopt.record import write_records

    if args.format == "dexgraspnet":
        if not args.hand:
            raise ValueError("--hand is required with --format dexgraspnet")
        if args.frame or args.width is not None:
            raise ValueError("--frame and --width apply to 4x4 formats only")
        if not args.input.is_file():
            raise FileNotFoundError(f"input file not found: {args.input}")
        try:
            grasps = list(np.load(args.input, allow_pickle=True))
        except (ValueError, OSError) as error:
            raise ValueError(f"{args.input}: not a numpy .npy of DexGraspNet dicts ({error})") from error
        target = convert.object_reference(args.object, args.scale) if args.object else None
        records = convert.from_dexgraspnet(grasps, hands.load_hand_spec(args.hand), target)
    else:
        if not args.object:
            raise ValueError(f"--object is required with --format {args.format}")
        target = convert.object_reference(args.object, args.scale)
        poses, widths = convert.read_pose_file(args.input)
        if args.frame is not None:
            frame, _ = convert.read_pose_file(args.frame)
            poses = conventions.check_poses(frame, "--frame pose")[0] @ conventions.check_poses(poses)
        if args.format == "matrix":
            if not args.hand:
                raise ValueError("--hand is required with --format matrix")
            if args.width is not None:
                raise ValueError("--width applies to gripper conventions (cgn-4x4) only")
            records = convert.from_matrices(poses, hands.load_hand_spec(args.hand), target)
        else:
            convention = conventions.get_convention(args.format.removesuffix("-4x4"))
            if args.hand and args.hand != convention.hand:
                raise ValueError(f"--format {args.format} is for hand '{convention.hand}', not '{args.hand}'")
            if args.width is not None:
                widths = args.width
            elif widths is None:
                widths = convention.max_width_m
            records = convert.from_gripper_poses(poses, widths, hands.load_hand_spec(convention.hand), target,
                                                 convention)
    write_records(args.out, records)
    clipped = sum(1 for r in records if r.provenance.get("width_clipped"))
    note = f" ({clipped} widths clipped to the joint limits)" if clipped else ""
    print(f"wrote {len(records)} {records[0].hand if records else ''} grasp records ({args.format}) to {args.out}{note}")
    return 0


def _grasps_from_config(path: Path) -> tuple[Path, Path, list[str]]:
    """(grasps.jsonl, default dataset folder, every object id the config asks for)."""
    from graspopt.synthesize_cli import object_refs

    values = read_config(path)
    if "out" not in values:
        raise ValueError(f"{path}: no `out:` build folder")
    build_dir = Path(values["out"])
    return build_dir / "grasps.jsonl", build_dir.parent, object_refs(values.get("object", "mug"), int(values.get("seed", 0)))


def _build(args) -> int:
    from graspopt.dataset.build import build_dataset

    commands = []
    all_objects = None
    if args.config is not None:
        grasps, default_out, all_objects = _grasps_from_config(args.config)
        grasps = args.grasps or grasps
        commands.append(f"python -m graspopt.synthesize --config {args.config}")
    elif args.grasps is not None:
        grasps, default_out = args.grasps, None
    else:
        raise ValueError("give --grasps FILE or --config FILE")
    out = args.out or default_out
    if out is None:
        raise ValueError("--out is required with --grasps")
    check_output_path(out, "dir")
    source = f"--config {args.config}" if args.config and not args.grasps else f"--grasps {grasps}"
    commands.append(f"python -m graspopt.dataset build {source} --out {out} --seed {args.seed}")
    report = build_dataset(grasps, out, seed=args.seed, name=args.name, build_commands=commands,
                           all_objects=all_objects)
    skipped = ", ".join(f"{v} {k}" for k, v in report.skipped.items()) or "none"
    print(f"read {report.read} records; skipped: {skipped}")
    for hand, counts in report.grasps.items():
        print(f"  {hand:<10} " + " ".join(f"{s} {n}" for s, n in counts.items()))
    print("  conversations " + " ".join(f"{s} {n}" for s, n in report.conversations.items()))
    print(f"wrote {len(report.files)} files to {out}")
    return 0


def _stats(args) -> int:
    from graspopt.dataset.stats import dataset_stats, format_reverify, format_stats, reverify

    print(format_stats(dataset_stats(args.dataset)))
    if args.penetration:
        from graspopt.acceptance import MAX_PENETRATION_CM
        from graspopt.dataset.stats import format_penetration, remeasure_penetration

        measured = remeasure_penetration(args.dataset, progress=True)
        print(format_penetration(measured, MAX_PENETRATION_CM))
        if any(m["penetration_cm"] > MAX_PENETRATION_CM for m in measured):
            return 1
    if args.reverify:
        result = reverify(args.dataset, args.reverify, args.seed)
        print(format_reverify(result))
        return 1 if result["mismatches"] else 0
    return 0


def _export(args) -> int:
    from graspopt import hands
    from graspopt.dataset.convert import to_dexgraspnet, to_matrices
    from graspopt.dataset.tables import load_records
    from graspopt.fileio import atomic_write

    check_output_path(args.out, "file")
    records = load_records(args.dataset, hand=args.hand, split=args.split)
    if args.format in CONVENTION_FORMATS:
        from graspopt.conventions import get_convention
        from graspopt.dataset.convert import to_gripper_poses

        convention = get_convention(args.format.removesuffix("-4x4"))
        if args.hand != convention.hand:
            raise ValueError(f"--format {args.format} is for hand '{convention.hand}', not '{args.hand}'")
        poses, widths = to_gripper_poses(records, convention)
        buffer = io.BytesIO()
        np.savez(buffer, poses=poses, widths=widths)
        atomic_write(args.out, buffer.getvalue())
        print(f"wrote {len(records)} {args.hand} grasps ({args.format}: poses, widths) to {args.out}")
        return 0
    if args.format == "matrix":
        array = to_matrices(records)
    else:
        array = np.empty(len(records), dtype=object)
        array[:] = to_dexgraspnet(records, hands.load_hand_spec(args.hand))
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=args.format == "dexgraspnet")
    atomic_write(args.out, buffer.getvalue())
    print(f"wrote {len(records)} {args.hand} grasps ({args.format}) to {args.out}")
    return 0


def _browse(args) -> int:
    from graspopt.dataset.browse import build_site

    check_output_path(args.out, "dir")

    report = build_site(args.dataset, args.out, name=args.name, object_ids=args.objects)
    print(f"wrote {report.files} files ({report.bytes / 1e6:.1f} MB) to {args.out}: {report.objects} object pages, "
          f"{report.grasps} grasps, in {report.seconds:.0f} s; open {args.out / 'index.html'}")
    return 0


@run_main
def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    from graspopt.dataset.tables import DatasetError

    try:
        return {"build": _build, "stats": _stats, "export": _export, "import": _import,
                "browse": _browse}[args.command](args)
    except (DatasetError, FileNotFoundError, ValueError) as error:
        message = str(error).splitlines()[0] if str(error) else type(error).__name__
        print(f"error: {message}", file=sys.stderr)
        return 2
