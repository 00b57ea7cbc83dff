"""MeshCat views: a hand beside or on an object, written as a self-contained HTML file.

    python -m graspopt.viz --hand allegro --object mug --out scene.html
    python -m graspopt.viz --grasp grasps.jsonl --out grasps.html     # one frame per grasp

Every view is framed by `graspopt.views`: the camera looks at the object's centre from a
distance set by the size of object and hand, grid and axes are off, the object is coloured by part
(`graspopt.scene.PART_COLOURS`) with a legend, contact points are marked and coloured by finger,
and a caption names hand, object, instruction and verification result. Several grasps become an
animation (grasp i at t = i s) inside the same file (Drake's `Meshcat.StaticHtml`) with a control
to step through them, each with its caption. Append ``#clean`` to the URL to hide the overlay.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

import numpy as np
from pydrake.geometry import Meshcat, MeshcatParams, Rgba, Sphere
from pydrake.math import RigidTransform

from graspopt import views
from graspopt.cli import check_output_path, existing_dir, run_main
from graspopt.record import atomic_write_text
from graspopt.scene import SceneConfig, build_scene

CONTACTS_PATH = "/contacts"


def _meshcat() -> Meshcat:
    params = MeshcatParams()
    params.port = None  # any free port; the server is only used to assemble the HTML
    return Meshcat(params)


def _hand_points(scene, plant_context) -> np.ndarray:
    """Origins of the hand's bodies in O (W == O in optimization scenes), (B, 3), m."""
    plant = scene.plant
    return np.array([plant.EvalBodyPoseInWorld(plant_context, plant.get_body(b)).translation()
                     for b in plant.GetBodyIndices(scene.hand_model)])


def frame_meshcat(meshcat: Meshcat, frame: views.CameraFrame) -> None:
    """Point MeshCat's camera at ``frame`` (O == W), hide grid and axes, plain background."""
    meshcat.SetCameraPose(np.asarray(frame.camera_O, float), np.asarray(frame.target_O, float))
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Axes", "visible", False)
    meshcat.SetProperty("/Background", "top_color", list(views.BACKGROUND_RGB))
    meshcat.SetProperty("/Background", "bottom_color", list(views.BACKGROUND_RGB))


def _add_markers(meshcat: Meshcat, index: int, markers: Sequence[views.ContactMarker]) -> str:
    """Spheres at grasp ``index``'s contact points under /contacts/g<index>; returns that path."""
    group = f"{CONTACTS_PATH}/g{index}"
    for k, marker in enumerate(markers):
        path = f"{group}/m{k}"
        meshcat.SetObject(path, Sphere(views.CONTACT_RADIUS_M), Rgba(*marker.rgba))
        meshcat.SetTransform(path, RigidTransform(np.asarray(marker.point_O, float)))
    meshcat.SetProperty(group, "visible", index == 0)
    return group


def scene_html(hand, obj, poses: list[tuple[RigidTransform, np.ndarray]], meshcat: Meshcat | None = None,
               captions: Sequence[views.Caption] | None = None,
               markers: Sequence[Sequence[views.ContactMarker]] | None = None) -> str:
    """Framed, captioned HTML of the hand at each (X_OH, q) on ``obj``; one pose is a still,
    several an animation with a step control.

    Args:
        hand: a hand spec or name.
        obj: the `ObjectInstance` (its frame O is the world).
        poses: (X_OH, full joint vector q in the spec's order) per grasp.
        captions: one per pose (default: hand and object, "not verified").
        markers: contact markers per pose (default: none).
    """
    if not poses:
        raise ValueError("a view needs at least one pose")
    meshcat = meshcat or _meshcat()
    scene = build_scene(hand, obj, SceneConfig(mode="optimization"), meshcat=meshcat)
    spec = scene.hand
    captions = list(captions) if captions is not None else [views.Caption(spec.name, obj.object_id)] * len(poses)
    markers = list(markers) if markers is not None else [[] for _ in poses]
    if len(captions) != len(poses) or len(markers) != len(poses):
        raise ValueError(f"{len(poses)} poses need as many captions and marker lists")
    context = scene.diagram.CreateDefaultContext()
    plant_context = scene.plant.GetMyMutableContextFromRoot(context)
    visualizer = next(
        system for system in scene.diagram.GetSystems() if type(system).__name__.startswith("MeshcatVisualizer")
    )

    def set_pose(index: int) -> None:
        X_OH, q = poses[index]
        context.SetTime(float(index))
        scene.plant.SetPositions(plant_context, scene.plant_positions(X_OH, q, base=scene.plant.GetPositions(plant_context)))

    groups = [_add_markers(meshcat, index, markers[index]) for index in range(len(poses))]
    if len(poses) > 1:
        animation = visualizer.StartRecording(set_transforms_while_recording=False)
    frames = []  # per grasp: the camera framing the object, that grasp's hand and its contacts
    for index in range(len(poses)):
        set_pose(index)
        points = np.vstack([_hand_points(scene, plant_context), np.array([m.point_O for m in markers[index]]).reshape(-1, 3)])
        frames.append(views.frame_camera(obj.vertices_O, points))
        scene.diagram.ForcedPublish(context)
        if len(poses) > 1:
            frame = animation.frame(float(index))
            for k, group in enumerate(groups):
                animation.SetProperty(frame, group, "visible", k == index)
    if len(poses) > 1:
        visualizer.StopRecording()
        animation.set_autoplay(False)
        visualizer.PublishRecording()
        set_pose(0)  # the still the page opens on: the first grasp
        scene.diagram.ForcedPublish(context)
    frame_meshcat(meshcat, frames[0])
    used = sorted({m.finger for grasp in markers for m in grasp})
    legend = views.part_legend(obj.part_names) + views.finger_legend(tuple(spec.fingers), used)
    overlay = views.overlay_html(captions, legend, [[p for p in g.split("/") if p] for g in groups],
                                 distances_m=[f.distance_m for f in frames])
    title = captions[0].lines()[0] + (f" (+{len(poses) - 1} more)" if len(poses) > 1 else "")
    return views.inject_overlay(meshcat.StaticHtml(), overlay, title=title)


def records_html(hand, obj, records: Sequence, annotations: Sequence[str | None] | None = None) -> str:
    """Framed HTML of grasp records of one hand on ``obj``: caption and contact markers from each record."""
    from graspopt import hands

    spec = hands.load_hand_spec(hand) if isinstance(hand, str) else hand
    records = list(records)
    annotations = list(annotations) if annotations is not None else [None] * len(records)
    poses = [(r.X_OH(), spec.joint_vector(r.joints)) for r in records]
    captions = [views.caption_for(r, obj.object_id, a) for r, a in zip(records, annotations)]
    markers = [views.contact_markers(r, tuple(spec.fingers)) for r in records]
    return scene_html(spec, obj, poses, captions=captions, markers=markers)


def default_pose(spec, obj) -> tuple[RigidTransform, np.ndarray]:
    """The hand open, beside the object: palm facing it along -x of O, 5 cm clear of its box."""
    from graspopt.geometry import approach_pose

    extent = np.asarray(obj.extent_m, float)
    point = np.array([extent[0] / 2, 0.0, 0.0])
    X_OH = approach_pose(spec, point, np.array([1.0, 0.0, 0.0]), 0.0, 0.05)
    return X_OH, spec.open_pose.copy()


@run_main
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
    parser.add_argument("--hand-dir", action="append", default=[], type=existing_dir, help="extra folder of hand models")
    args = parser.parse_args(argv)
    check_output_path(args.out, "file")
    from graspopt import hands, objects
    from graspopt.batch import no_records_message
    from graspopt.record import RecordError, read_records

    try:
        records = []
        if args.grasp:
            loaded, errors = read_records(args.grasp)
            for line, message in errors:
                print(f"{args.grasp}:{line}: skipped: {message}", file=sys.stderr)
            records = [record for _, record in loaded]
            if not records:
                raise RecordError(no_records_message(args.grasp, errors))
        hand = args.hand or records[0].hand if (args.hand or records) else None
        ref = args.object or (records[0].object.ref if records else None)
        if hand is None or ref is None:
            raise ValueError("give --hand and --object, or --grasp with records")
        spec = hands.load_hand_spec(hand, extra_dirs=[str(d) for d in args.hand_dir])
        obj = objects.load_object(ref, seed=args.seed) if args.object or not records else records[0].object.load()
        chosen = [r for r in records if r.hand == spec.name and _on(r, obj)]
    except (ValueError, FileNotFoundError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if records and len(chosen) < len(records):
        print(f"note: showing the {len(chosen)} of {len(records)} records of {spec.name} on {obj.object_id}; a page "
              "shows one hand on one object (pick others with --hand and --object)", file=sys.stderr)
    if chosen:
        page = records_html(spec, obj, chosen)
    else:
        page = scene_html(spec, obj, [default_pose(spec, obj)])
    count = max(len(chosen), 1)
    atomic_write_text(args.out, page)
    print(f"wrote {args.out} ({count} pose{'s' if count > 1 else ''} of {spec.name} on {obj.object_id})")
    return 0


def _on(record, obj) -> bool:
    """Is the record's grasp on this object (its id, or the file or folder it was loaded from)?"""
    if record.object.id is not None:
        return record.object.id == obj.object_id
    return record.object.path is not None and Path(record.object.path).resolve() == Path(obj.source).resolve()


if __name__ == "__main__":
    sys.exit(main())
