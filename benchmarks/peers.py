"""Peers benchmark: Contact-GraspNet's Panda grasps graded by this project's verifier, beside its own synthesis.

    python benchmarks/peers.py [--categories 10] [--top 10] [--seed 0] [--out benchmarks/out/peers]

Needs the optional extra ``peers`` (Contact-GraspNet, ``cgn-pytorch`` 0.4.3 with torch-cluster
built from source; see BUILD.md, "Peers benchmark"). For each of the first N library categories
(instance seed 0, the objects of benchmarks/synthesis.py) it

1. renders one simulated depth view of the object standing on a table (ray casting on the mesh:
   a pinhole camera 0.6 m from the object, 45 deg above the table) into a z-up, mean-centred
   cloud of object and table points, as cgn-pytorch's ``inference()`` expects;
2. runs Contact-GraspNet on it (the model's forward exactly as ``inference()`` calls it, with its
   ``gripper_width=0.08``, which clamps the predicted opening to [-0.08, 0.04] m for the pose and
   to [0, 0.04] m for the width, but keeping the widths, which ``inference()`` drops) and keeps
   the 10 most confident grasps whose contact point is on the object;
3. maps them through the cgn-4x4 importer (`graspopt.conventions.CGN_PANDA`) to records of the
   project's Panda, and grades them with the ``lift`` protocol three ways: raw (the predicted
   width as the start), after `graspopt.refine` (a failed refinement counts as a failure), and
   open-then-close (``lift+pregrasp``: fingers open, wrist backed off 5 mm, moves in, then closes).

The project's own Panda synthesis on the same objects (benchmarks/synthesis.py's setting; its
shards are reused) is the last row: n is its attempts, Suc its yield. Every random step is seeded.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import json
import os
import random
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import git_commit, median, rate_with_interval, table  # noqa: E402

from graspopt import conventions, objects  # noqa: E402
from graspopt.dataset.convert import from_gripper_poses  # noqa: E402
from graspopt.record import ObjectRef, record_to_dict, write_records  # noqa: E402

INSTALL_HINT = (
    "Contact-GraspNet is not installed: this benchmark needs the optional extra 'peers' in its own venv "
    "(torch-cluster builds from source, ~20 min on 2 cores):\n"
    "  python3.11 -m venv /work/venvs/peers && /work/venvs/peers/bin/pip install torch==2.13.0 "
    "-r requirements.lock\n"
    "  MAX_JOBS=1 /work/venvs/peers/bin/pip install --no-build-isolation torch_geometric==2.5.3 torch-cluster\n"
    "  /work/venvs/peers/bin/pip install --no-deps cgn-pytorch==0.4.3\n"
    "then: PYTHONPATH=$PWD /work/venvs/peers/bin/python benchmarks/peers.py  (see BUILD.md)"
)
CGN_GRIPPER_WIDTH_M = 0.08  # what inference() passes; the model clamps widths at half of it, 0.04 m


# --- the camera ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class DepthView:
    """A pinhole depth camera looking at the object's bounding-box centre.

    Attributes:
        distance_m: camera to the object's centre.
        elevation_deg / azimuth_deg: camera direction from the centre (above the table, about z_O).
        fov_deg / pixels: square image, field of view and resolution.
        table_radius_m: table points farther than this from the object's centre (in xy) are cropped.
        noise_m: standard deviation of Gaussian depth noise along each ray (0: exact).
        seed: seed of the noise.
    """

    distance_m: float = 0.6
    elevation_deg: float = 45.0
    azimuth_deg: float = 30.0
    fov_deg: float = 30.0
    pixels: int = 200
    table_radius_m: float = 0.12
    noise_m: float = 0.0
    seed: int = 0


def camera_rays(target_O: np.ndarray, view: DepthView) -> tuple[np.ndarray, np.ndarray]:
    """(camera position (3,), unit ray directions (pixels^2, 3)) in O."""
    elevation, azimuth = math.radians(view.elevation_deg), math.radians(view.azimuth_deg)
    offset = np.array([math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth),
                       math.sin(elevation)])
    camera = np.asarray(target_O, float) + view.distance_m * offset
    forward = -offset
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    half = math.tan(math.radians(view.fov_deg) / 2)
    u, v = np.meshgrid(np.linspace(-half, half, view.pixels), np.linspace(-half, half, view.pixels))
    directions = forward + u.reshape(-1, 1) * right + v.reshape(-1, 1) * up
    return camera, directions / np.linalg.norm(directions, axis=1, keepdims=True)


def depth_view_cloud(mesh, view: DepthView = DepthView()) -> tuple[np.ndarray, np.ndarray]:
    """(points (N, 3) in O, is_object (N,) bool): what one depth camera sees of the object standing
    on a table (the plane z = the mesh's lowest z), the first surface along each ray."""
    lo, hi = mesh.bounds
    target = (lo + hi) / 2
    camera, directions = camera_rays(target, view)
    origins = np.broadcast_to(camera, directions.shape)
    depth = np.full(len(directions), np.inf)
    is_object = np.zeros(len(directions), bool)
    downward = directions[:, 2] < -1e-9
    depth[downward] = (lo[2] - camera[2]) / directions[downward, 2]  # the table plane
    radius = np.linalg.norm(hi - lo) / 2  # only rays through the bounding sphere can hit the object
    along = (target - camera) @ directions.T
    near = np.flatnonzero(np.linalg.norm(camera + along[:, None] * directions - target, axis=1) <= radius)
    locations, rays, _ = mesh.ray.intersects_location(origins[near], directions[near], multiple_hits=False)
    rays = near[rays]
    hit = np.linalg.norm(locations - camera, axis=1)
    nearer = hit < depth[rays]
    depth[rays[nearer]] = hit[nearer]
    is_object[rays[nearer]] = True
    if view.noise_m > 0:
        depth = depth + np.random.default_rng(view.seed).normal(0.0, view.noise_m, depth.shape)
    points = camera + depth[:, None] * directions
    keep = np.isfinite(depth) & (is_object | (np.linalg.norm(points[:, :2] - target[:2], axis=1) <= view.table_radius_m))
    return points[keep], is_object[keep]


def centred(points_O: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the cloud in frame C, X_OC (4, 4)): C is O translated to the cloud's mean (z stays up)."""
    mean = points_O.mean(axis=0)
    X_OC = np.eye(4)
    X_OC[:3, 3] = mean
    return points_O - mean, X_OC


# --- Contact-GraspNet ------------------------------------------------------------------------------
def load_cgn():
    """The pretrained model shipped in cgn-pytorch (CPU), or SystemExit with how to install it."""
    try:
        from cgn_pytorch import from_pretrained
    except ImportError as error:
        raise SystemExit(f"{INSTALL_HINT}\n(import failed: {error})") from error
    model, _, _ = from_pretrained(device="cpu")
    return model.eval()


def cgn_predict(model, cloud_C: np.ndarray, is_object: np.ndarray, top: int, seed: int):
    """(poses X_CG (k, 4, 4), widths (k,) m, confidences (k,)): the ``top`` most confident grasps
    whose contact point is on the object, as cgn-pytorch's ``inference()`` computes them (its
    20,000-point subsample and 2,048-point farthest-point sample, seeded here) but keeping widths."""
    import torch
    from torch_geometric.nn import fps

    random.seed(seed)
    torch.manual_seed(seed)
    if len(cloud_C) > 20000:
        keep = np.array(random.sample(range(len(cloud_C) - 1), 20000))
        cloud_C, is_object = cloud_C[keep], is_object[keep]
    pcd = torch.tensor(cloud_C, dtype=torch.float32)
    batch = torch.zeros(len(pcd), dtype=torch.int64)
    with torch.no_grad():
        idxs = fps(pcd, batch, 2048 / len(pcd))
        _, grasps, confidence, widths, _, _ = model(pcd[:, 3:], pcd_poses=pcd[:, :3], batch=batch, idxs=idxs,
                                                    gripper_depth=conventions.CGN_PANDA.contact_depth_m,
                                                    gripper_width=CGN_GRIPPER_WIDTH_M)
    grasps = grasps.reshape(-1, 4, 4).numpy().astype(float)
    confidence = torch.sigmoid(confidence).reshape(-1).numpy() * is_object[idxs.numpy()]
    widths = widths.reshape(-1).numpy().astype(float)
    order = np.argsort(-confidence, kind="stable")[:top]
    order = order[confidence[order] > 0]
    return grasps[order], widths[order], confidence[order]


def cgn_records(poses_C: np.ndarray, widths: np.ndarray, X_OC: np.ndarray, object_id: str, spec):
    """Records of the project's Panda for CGN poses in the centred cloud frame C."""
    return from_gripper_poses(X_OC @ poses_C, widths, spec, ObjectRef(id=object_id), conventions.CGN_PANDA,
                              source="contact-graspnet", id_prefix="cgn-")


# --- grading ---------------------------------------------------------------------------------------
@dataclass
class Tally:
    """Grasps graded one way: how many, how many held, their start penetrations (cm), time (s)."""

    n: int = 0
    passed: int = 0
    penetration_cm: list = dataclasses.field(default_factory=list)
    seconds: float = 0.0

    def add(self, passed: bool, penetration_cm: float) -> None:
        self.n += 1
        self.passed += bool(passed)
        self.penetration_cm.append(penetration_cm)


def grade_object(records, bench, tallies: dict[str, Tally]) -> list[dict]:
    """Verify the records raw, refined and open-then-close; returns the refined records (JSON)."""
    from graspopt.record import RecordError
    from graspopt.refine import refine_record

    refined_out = []
    raw, pregrasp = bench.verifier("lift"), bench.verifier("lift+pregrasp")  # open-then-close
    for record in records:
        q = bench.spec.joint_vector(record.joints)
        result = raw.verify(record.X_OH(), q)
        tallies["raw"].add(result.passed, result.initial_penetration_cm)
        result = pregrasp.verify(record.X_OH(), q)
        tallies["open-then-close"].add(result.passed, result.initial_penetration_cm)
        try:
            refined = record_to_dict(refine_record(record, bench, protocol="lift"))
        except (RecordError, ValueError) as error:
            print(f"  refine error on {record.record_id}: {error}", file=sys.stderr)
            tallies["refined"].add(False, float("nan"))
            continue
        diagnostics = refined["metrics"]["refine"]
        verification = refined["metrics"].get("verification") or {}
        success = bool(diagnostics["success"]) and bool(verification.get("passed", False))
        tallies["refined"].add(success, verification.get("initial_penetration_cm", float("nan"))
                               if diagnostics["success"] else float("nan"))  # of refined grasps only
        tallies["refined"].seconds += diagnostics["time_s"]
        refined_out.append(refined)
    return refined_out


def synthesis_row(refs: list[str], out: Path, workers: int) -> list:
    """The project's Panda synthesis on ``refs`` (benchmarks/synthesis.py's setting, resumable)."""
    from graspopt.synthesize import SynthesisConfig, synthesize

    summary = synthesize(["panda"], refs, 3, 0, out, SynthesisConfig(attempts_per_batch=8, max_batches=2),
                         workers=workers, progress=False)
    rows = [row for row in summary["rows"] if row["hand"] == "panda"]
    attempts = sum(row["attempts"] for row in rows)
    verified = sum(row["verified"] for row in rows)
    kept = [json.loads(line) for line in (out / "grasps.jsonl").read_text().splitlines() if line]
    penetration = [data["metrics"]["penetration_cm"] for data in kept if data["hand"] == "panda"]
    cpu = sum(row["cpu_s"] for row in rows)
    return ["project Panda synthesis (attempts; Suc = yield)", attempts, rate_with_interval(verified, attempts),
            median(penetration), max(penetration, default=float("nan")), cpu / max(1, len(refs))]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--categories", type=int, default=10)
    parser.add_argument("--top", type=int, default=10, help="CGN grasps kept per object")
    parser.add_argument("--seed", type=int, default=0, help="seed of CGN's subsample and point sampling")
    parser.add_argument("--threads", type=int, default=2, help="torch threads for CGN")
    parser.add_argument("--synthesis-out", type=Path, default=Path("benchmarks/out/synthesis"))
    parser.add_argument("--skip-synthesis", action="store_true")
    parser.add_argument("--workers", type=int, default=1, help="synthesis workers")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/out/peers"),
                        help="folder for the imported and refined CGN records (JSONL)")
    args = parser.parse_args()
    model = load_cgn()
    import torch

    wall_start = time.perf_counter()
    from graspopt.workbench import get_workbench

    torch.set_num_threads(args.threads)
    categories = objects.list_categories()[: args.categories]
    refs = [objects.make_object(category, 0).object_id for category in categories]
    ways = ("raw", "refined", "open-then-close")
    tallies = {way: Tally() for way in ways}
    imported, refined, inference_s = [], [], []
    view = DepthView()
    for ref in refs:
        bench = get_workbench("panda", ref)
        cloud_O, is_object = depth_view_cloud(bench.object.mesh, view)
        cloud_C, X_OC = centred(cloud_O)
        began = time.perf_counter()
        poses, widths, confidence = cgn_predict(model, cloud_C, is_object, args.top, args.seed)
        inference_s.append(time.perf_counter() - began)
        records = cgn_records(poses, widths, X_OC, ref, bench.spec)
        records = [r.with_updates(provenance={**r.provenance, "confidence": float(c), "cloud_points": len(cloud_O)})
                   for r, c in zip(records, confidence)]
        imported.extend(records)
        refined.extend(grade_object(records, bench, tallies))
        print(f"  {ref}: {len(cloud_O)} points ({int(is_object.sum())} on the object), {len(records)} grasps, "
              f"widths {np.round(widths, 3).tolist()}", file=sys.stderr)
    write_records(args.out / "cgn_imported.jsonl", imported)
    write_records(args.out / "cgn_refined.jsonl", refined)
    per_object = float(np.mean(inference_s))
    rows = []
    for way in ways:
        tally = tallies[way]
        seconds = per_object + (tally.seconds / len(refs) if way == "refined" else 0.0)
        rows.append([f"CGN {way}", tally.n, rate_with_interval(tally.passed, tally.n), median(tally.penetration_cm),
                     max((p for p in tally.penetration_cm if p == p), default=float("nan")), seconds])
    if not args.skip_synthesis:
        rows.append(synthesis_row(refs, args.synthesis_out, args.workers))
    print(f"# peers: commit {git_commit()}; categories {', '.join(categories)} (seed 0); cgn-pytorch 0.4.3, "
          f"one {view.pixels}x{view.pixels} depth view ({view.distance_m} m, {view.elevation_deg:.0f} deg), top-"
          f"{args.top} on the object, seed {args.seed}; protocol lift; {args.threads} torch threads; "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}; {time.perf_counter() - wall_start:.0f} s")
    print(table(["grasps", "n", "lift Suc [95% Wilson]", "median pen cm", "max pen cm", "s / object"], rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
