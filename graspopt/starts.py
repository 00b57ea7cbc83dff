"""Antipodal starts for the grasp program: hand poses built from contact pairs on the mesh.

A start here is the open hand placed so that its closing axis runs through two surface points
whose normals oppose each other within a friction cone along that axis (an antipodal pair, as
GPD-style samplers use for parallel grippers), the pair's midpoint at the hand's grasp centre and
the pair's distance within the hand's aperture. The approach direction is any direction across
the pair; candidates are pruned in one batched signed-distance query (the open hand's surface
samples against the real mesh) before anything reaches Drake, and the most antipodal
collision-free one is closed onto the object.

Only the mesh is used: surface samples, their normals and part labels. Nothing depends on how
an object was made (library category, dimensions, shape hints), so an imported mesh gets the
same treatment. For the Panda the closing axis is the finger axis; for the Barrett and Jaco it is
the thumb-to-fingers axis (an opposed-finger grip); for the Allegro and Shadow it is the
thumb-to-fingers axis too, and the first point of each pair cycles over the object's parts, so
starts spread over every part.

Frames: O object, H hand; metres, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from graspopt import metrics
from graspopt.geometry import frame_from_xy, tangent_basis


@dataclass(frozen=True)
class AntipodalConfig:
    """How antipodal starts are sampled and pruned.

    Attributes:
        cone_half_angle_rad: both normals lie within this angle of the closing axis (inward at
            the first point, outward at the second); 0.35 rad (20 deg) is well inside the
            friction cone of mu = 0.6 (31 deg).
        first_points: first points drawn per attempt (on the attempt's part).
        max_pairs: pairs kept per attempt (uniformly among the valid ones).
        approach_directions: approach directions tried per pair, evenly spaced about its axis.
        aperture_margin_m: pairs are at most the open aperture minus this apart.
        min_gap_m: open-hand surface samples must stay at least this far outside the mesh
            (negative allows a small overlap).
        hand_samples: open-hand surface samples used by the batched collision check.
        ranked_starts: close this many starts (different pairs) and keep the best by the attempt's
            start score (touching fingers, then force-closure residual); 1 keeps the first.
        advance: after placing the open hand, sphere-trace it along its approach axis until it
            nearly touches (the palm comes to the object, as in a power grasp) before closing.
    """

    cone_half_angle_rad: float = 0.35
    first_points: int = 48
    max_pairs: int = 12
    approach_directions: int = 8
    aperture_margin_m: float = 0.006
    min_gap_m: float = 0.0005
    hand_samples: int = 256
    ranked_starts: int = 1
    advance: bool = False


@dataclass(frozen=True)
class HandFrame:
    """What antipodal starts need of a hand, in H (m): closing and approach axes (unit,
    orthogonal), grasp centre, open and closed aperture along the closing axis, open-hand
    surface samples (N, 3), and each finger's side of the centre along the closing axis (+1 or
    -1: where its open fingertip lies; 0 on the centre)."""

    closing_H: np.ndarray
    approach_H: np.ndarray
    centre_H: np.ndarray
    aperture_open_m: float
    aperture_closed_m: float
    open_points_H: np.ndarray
    finger_sides: tuple[tuple[str, float], ...] = ()
    centre_path: tuple[tuple[float, tuple[float, float, float]], ...] = ()

    def centre_at(self, aperture_m: float) -> np.ndarray:
        """The grasp centre (H, m) for an object ``aperture_m`` wide across the closing axis: where
        the fingertips' centre is when they are that far apart on their way from open to closed
        (``centre_path``, interpolated), or ``centre_H`` when the frame has no path."""
        if not self.centre_path:
            return self.centre_H
        apertures = np.array([aperture for aperture, _ in self.centre_path])
        centres = np.array([centre for _, centre in self.centre_path])
        return np.array([np.interp(aperture_m, apertures, centres[:, k]) for k in range(3)])


def hand_frame(kinematics, samples: int, fingers: tuple[str, ...] | None = None,
               closed_q: np.ndarray | None = None) -> HandFrame:
    """The `HandFrame` of a hand from its `graspopt.hands.HandKinematics` (closing axis,
    fingertips, surface samples at the open pose).

    With ``fingers`` (a subset with fingertips on both sides of the hand's closing axis, such as
    the thumb and index of a pinch), the frame is that subset's: the closing axis runs from the
    subset's fingertips on one side to those on the other (same sense as the hand's), and the
    centre and apertures are theirs, so a start puts *those* fingertips around a pair.
    ``closed_q`` replaces the hand's closed pose (e.g. `GraspProgram.pinch_pose`).
    """
    spec = kinematics.spec
    approach = np.array(spec.approach_axis_H, dtype=float)
    approach = approach / np.linalg.norm(approach)
    closing = np.asarray(kinematics.closing_axis_H(), float)
    identity = RigidTransform()
    closed_q = spec.closed_pose if closed_q is None else closed_q
    open_tips = kinematics.fingertip_positions(identity, spec.open_pose)
    closed_tips = kinematics.fingertip_positions(identity, closed_q)
    names = [name for name in open_tips if fingers is None or name in fingers]
    tips_open = np.array([open_tips[name] for name in names])
    tips_closed = np.array([closed_tips[name] for name in names])
    if fingers is not None:
        side = np.sign(np.round((tips_open - tips_open.mean(axis=0)) @ closing, 4))
        if not (side > 0).any() or not (side < 0).any():
            raise ValueError(f"fingers {sorted(fingers)} do not face each other across the closing axis")
        middle = 0.5 * (tips_open + tips_closed)
        closing = middle[side > 0].mean(axis=0) - middle[side < 0].mean(axis=0)
    closing = closing - np.dot(closing, approach) * approach
    closing /= np.linalg.norm(closing)
    centre = 0.5 * (tips_open + tips_closed).mean(axis=0)
    along_open = tips_open @ closing
    centre = centre + (0.5 * (along_open.max() + along_open.min()) - centre @ closing) * closing
    path = ()
    if fingers is not None:  # a pinch: where its fingertips meet depends on how far apart they stop
        u_open, u_closed = spec.reduce(spec.open_pose), spec.reduce(closed_q)
        steps = []
        for fraction in np.linspace(0.0, 1.0, 21):
            q = np.clip(spec.expand(u_open + fraction * (u_closed - u_open)), spec.lower, spec.upper)
            tips = kinematics.fingertip_positions(identity, q)
            points = np.array([tips[name] for name in names])
            steps.append((float((points[side > 0].mean(axis=0) - points[side < 0].mean(axis=0)) @ closing),
                          tuple(float(value) for value in points.mean(axis=0))))
        path = tuple(sorted(steps))
    return HandFrame(
        closing_H=closing, approach_H=approach, centre_H=centre, centre_path=path,
        aperture_open_m=float(along_open.max() - along_open.min()),
        aperture_closed_m=float(np.ptp(tips_closed @ closing)),
        open_points_H=np.asarray(kinematics.sample_surface_points(identity, spec.open_pose, samples, seed=0)),
        finger_sides=tuple((finger, float(np.sign(np.round((tip - centre) @ closing, 4))))
                           for finger, tip in open_tips.items()),
    )


def antipodal_pairs(points_O: np.ndarray, normals_O: np.ndarray, first: np.ndarray, min_distance_m: float,
                    max_distance_m: float, cone_half_angle_rad: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every antipodal pair (i in ``first``, j any sample): ``min_distance_m <= |p_j - p_i| <=
    max_distance_m`` and, with d = (p_j - p_i) / |p_j - p_i|, both -n_i . d and n_j . d at least
    cos(cone half angle) (outward unit normals, O).

    Returns:
        (i, j, quality): indices into ``points_O`` and min(-n_i . d, n_j . d) in [cos, 1].
    """
    first = np.asarray(first, dtype=np.int64)
    delta = points_O[None, :, :] - points_O[first][:, None, :]  # (F, N, 3)
    distance = np.linalg.norm(delta, axis=2)
    inside = (distance >= max(min_distance_m, 1e-6)) & (distance <= max_distance_m)
    direction = delta / np.where(distance > 0, distance, 1.0)[:, :, None]
    at_first = -np.einsum("fk,fnk->fn", normals_O[first], direction)
    at_second = np.einsum("nk,fnk->fn", normals_O, direction)
    cosine = math.cos(cone_half_angle_rad)
    valid = inside & (at_first >= cosine) & (at_second >= cosine)
    rows, cols = np.nonzero(valid)
    return first[rows], cols, np.minimum(at_first, at_second)[rows, cols]


def pair_poses(frame: HandFrame, p_i: np.ndarray, p_j: np.ndarray, approach_directions: int,
               phase_rad: float, signs: tuple[float, ...] = (1.0, -1.0)) -> list[RigidTransform]:
    """X_OH candidates for one pair: the closing axis along p_j - p_i (both ways, or the
    ``signs`` given: +1 puts the fingers of side +1 (`HandFrame.finger_sides`) at p_j), the grasp
    centre at the pair's midpoint, the approach at ``approach_directions`` evenly spaced angles
    (offset by ``phase_rad``) about the axis."""
    axis = (p_j - p_i) / np.linalg.norm(p_j - p_i)
    u, v = tangent_basis(axis)
    middle = 0.5 * (p_i + p_j)
    centre_H = frame.centre_at(float(np.linalg.norm(p_j - p_i)))
    frame_H = frame_from_xy(frame.closing_H, frame.approach_H)
    poses = []
    for k in range(approach_directions):
        angle = phase_rad + 2.0 * math.pi * k / approach_directions
        approach_O = math.cos(angle) * u + math.sin(angle) * v
        for sign in signs:
            closing_O = sign * axis
            frame_O = frame_from_xy(closing_O, approach_O)
            R_OH = frame_O @ frame_H.T
            poses.append(RigidTransform(RotationMatrix(R_OH), middle - R_OH @ centre_H))
    return poses


def clearances(frame: HandFrame, poses: list[RigidTransform], mesh) -> np.ndarray:
    """Smallest signed distance (m, positive outside) of the open hand's samples to the mesh at
    each pose; one batched query for all poses."""
    if not poses:
        return np.zeros(0)
    points = np.vstack([X.rotation().matrix() @ frame.open_points_H.T + X.translation()[:, None] for X in poses]
                       ).reshape(len(poses), 3, -1).transpose(0, 2, 1).reshape(-1, 3)
    signed = metrics.signed_distance_to_mesh(points, mesh)
    return signed.reshape(len(poses), -1).min(axis=1)


def antipodal_starts(frame: HandFrame, surface, part_mask: np.ndarray, mesh, rng: np.random.Generator,
                     config: AntipodalConfig = AntipodalConfig(), count: int = 1,
                     second_mask: np.ndarray | None = None, signs: tuple[float, ...] = (1.0, -1.0)
                     ) -> list[RigidTransform]:
    """Up to ``count`` collision-free open-hand poses X_OH, each around a different antipodal pair
    whose first point is on ``part_mask`` (bool over the surface samples), and whose second
    point is on ``second_mask`` if given; [] if there is none. ``signs`` as in `pair_poses`.

    Among up to ``max_pairs`` random valid pairs, most antipodal first (ties: the order drawn),
    each pair contributes its first collision-free approach direction.
    """
    candidates = np.flatnonzero(part_mask)
    if len(candidates) == 0:
        return []
    first = rng.choice(candidates, size=min(config.first_points, len(candidates)), replace=False)
    i, j, quality = antipodal_pairs(surface.points_O, surface.normals_O, first,
                                    frame.aperture_closed_m, frame.aperture_open_m - config.aperture_margin_m,
                                    config.cone_half_angle_rad)
    if second_mask is not None:
        on_second = np.asarray(second_mask, bool)[j]
        i, j, quality = i[on_second], j[on_second], quality[on_second]
    if len(i) == 0:
        return []
    keep = rng.permutation(len(i))[: config.max_pairs]
    keep = keep[np.argsort(-quality[keep], kind="stable")]
    phase = float(rng.uniform(0.0, 2.0 * math.pi))
    per_pair = len(signs) * config.approach_directions
    poses = [X for index in keep for X in pair_poses(frame, surface.points_O[i[index]], surface.points_O[j[index]],
                                                      config.approach_directions, phase, signs)]
    free = (clearances(frame, poses, mesh) >= config.min_gap_m).reshape(len(keep), per_pair)
    chosen = [poses[rank * per_pair + int(np.argmax(row))] for rank, row in enumerate(free) if row.any()]
    return chosen[:count]
