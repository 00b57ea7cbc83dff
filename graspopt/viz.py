"""MeshCat views: a hand beside or on an object, written as a self-contained HTML file.

    python -m graspopt.viz --hand allegro --object mug --out scene.html
    python -m graspopt.viz --grasp grasps.jsonl --out grasps.html     # one frame per grasp

The object is coloured by part (`graspopt.scene.PART_COLOURS`); several grasps become an animation
(one grasp per second) inside the same file (Drake's `Meshcat.StaticHtml`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams
from pydrake.math import RigidTransform

from graspopt.record import atomic_write_text
from graspopt.scene import SceneConfig, build_scene


def _meshcat() -> Meshcat:
    params = MeshcatParams()
    params.port = None  # any free port; the server is only used to assemble the HTML
    return Meshcat(params)


def scene_html(hand, obj, poses: list[tuple[RigidTransform, np.ndarray]], meshcat: Meshcat | None = None) -> str:
    """HTML of the hand at each (X_OH, q) on ``obj``; one pose is a still, several an animation."""
    meshcat = meshcat or _meshcat()
    scene = build_scene(hand, obj, SceneConfig(mode="optimization"), meshcat=meshcat)
    context = scene.diagram.CreateDefaultContext()
    plant_context = scene.plant.GetMyMutableContextFromRoot(context)
    visualizer = next(
        system for system in scene.diagram.GetSystems() if type(system).__name__.startswith("MeshcatVisualizer")
    )
    if len(poses) > 1:
        visualizer.StartRecording(set_transforms_while_recording=False)
    for index, (X_OH, q) in enumerate(poses):
        context.SetTime(float(index))
        scene.plant.SetPositions(plant_context, scene.plant_positions(X_OH, q, base=scene.plant.GetPositions(plant_context)))
        scene.diagram.ForcedPublish(context)
    if len(poses) > 1:
        visualizer.StopRecording()
        visualizer.PublishRecording()
    return meshcat.StaticHtml()


def default_pose(spec, obj) -> tuple[RigidTransform, np.ndarray]:
    """The hand open, beside the object: palm facing it along -x of O, 5 cm clear of its box."""
    from graspopt.synthesis import approach_pose

    extent = np.asarray(obj.extent_m, float)
    point = np.array([extent[0] / 2, 0.0, 0.0])
    X_OH = approach_pose(spec, point, np.array([1.0, 0.0, 0.0]), 0.0, 0.05)
    return X_OH, spec.open_pose.copy()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m graspopt.viz",
        description="Write a self-contained MeshCat HTML view of a hand and an object (or of grasp records).",
        epilog="example: python -m graspopt.viz --hand allegro --object mug --out scene.html",
    )
    parser.add_argument("--hand", help="hand name (default: the first grasp's hand)")
    parser.add_argument("--object", help="library id, category or mesh path (default: the first grasp's object)")
    parser.add_argument("--seed", type=int, default=0, help="object seed when --object is a category")
    parser.add_argument("--grasp", type=Path, help="JSONL of grasp records to show (same hand and object)")
    parser.add_argument("--out", type=Path, required=True, help="output .html")
    parser.add_argument("--hand-dir", action="append", default=[])
    args = parser.parse_args(argv)
    from graspopt import hands, objects
    from graspopt.record import RecordError, read_records

    try:
        records = []
        if args.grasp:
            loaded, errors = read_records(args.grasp)
            for line, message in errors:
                print(f"{args.grasp}:{line}: skipped: {message}", file=sys.stderr)
            records = [record for _, record in loaded]
            if not records:
                raise RecordError(f"no valid grasp records in {args.grasp}")
        hand = args.hand or records[0].hand if (args.hand or records) else None
        ref = args.object or (records[0].object.ref if records else None)
        if hand is None or ref is None:
            raise ValueError("give --hand and --object, or --grasp with records")
        spec = hands.load_hand_spec(hand, extra_dirs=args.hand_dir)
        obj = objects.load_object(ref, seed=args.seed) if args.object or not records else records[0].object.load()
        chosen = [r for r in records if r.hand == spec.name]
        poses = [(r.X_OH(), spec.joint_vector(r.joints)) for r in chosen] or [default_pose(spec, obj)]
    except (ValueError, FileNotFoundError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    atomic_write_text(args.out, scene_html(spec, obj, poses))
    print(f"wrote {args.out} ({len(poses)} pose{'s' if len(poses) > 1 else ''} of {spec.name} on {obj.object_id})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
