"""Refinement's starts on the instructed parts: where the post-solver begins its projection
when the proposal's own pose does not keep the instruction (`graspopt.refine.refine_pose`).

Surface starts spread over a part, antipodal starts on it or across two parts, pinches of the
fingers an instruction names, and the release of fingers that hold another part. Only the mesh,
its part labels and the hand spec are used. Frames: O object, H hand; metres, radians.
"""

from __future__ import annotations

import zlib

import numpy as np
from pydrake.math import RigidTransform

from graspopt.record import part_matches
from graspopt.synthesis import GraspProgram, HandPose, ProgramFailure


def palm_point_O(program: GraspProgram, X_OH: RigidTransform) -> np.ndarray:
    """The hand's palm point at wrist pose X_OH, in O (m)."""
    return X_OH @ np.asarray(program.spec.palm_point_H, float)


def part_points(surface, part_index: int, palm_O: np.ndarray, count: int) -> np.ndarray:
    """Indices of up to ``count`` surface samples on the part: the one nearest ``palm_O`` (O,
    metres), then each next the sample farthest from those already picked, so the starts spread
    over the whole part. Deterministic; empty if the part has no samples."""
    candidates = np.flatnonzero(surface.labels == part_index)
    if len(candidates) == 0 or count <= 0:
        return candidates[:0]
    points = surface.points_O[candidates]
    picked = [int(np.argmin(np.linalg.norm(points - palm_O, axis=1)))]
    nearest = np.linalg.norm(points - points[picked[0]], axis=1)
    while len(picked) < min(count, len(candidates)):
        picked.append(int(np.argmax(nearest)))
        nearest = np.minimum(nearest, np.linalg.norm(points - points[picked[-1]], axis=1))
    return candidates[picked]


def part_starts(program: GraspProgram, X_OH: RigidTransform, part: str, surface, count: int, score=None):
    """Closed synthesis-style starts on the instructed ``part``, nearest the proposal first
    (`part_points`): the palm at the approach standoff above the sample, approaching along its
    inward normal, the closing axis lined up with the part's grip direction, at four rolls (0,
    180, +-90 deg); ``score(pose)`` (higher is better) keeps the best roll. Yields (label,
    closed pose); nothing if the object has no such part.

    Args:
        surface: the object's `graspopt.objects.SurfaceSamples` (the workbench's cached ones).
    """
    from graspopt.synthesis import grip_direction

    if part not in program.object.part_names:
        return
    index = program.object.part_names.index(part)
    palm_O = palm_point_O(program, X_OH)
    on_part = surface.labels == index
    rolls = (0.0, np.pi, np.pi / 2, -np.pi / 2)
    for rank, pick in enumerate(part_points(surface, index, palm_O, count)):
        p_O, n_O = surface.points_O[pick], surface.normals_O[pick]
        grip = grip_direction(surface.points_O[on_part], p_O, n_O, normals_O=surface.normals_O[on_part])
        closed = program.initialise(p_O, n_O, rolls, grip, score=score)
        if not isinstance(closed, ProgramFailure):
            where = "nearest the proposal" if rank == 0 else f"spread {rank}"
            yield f"started on the {part} ({where}) and approached", closed


def instructed_part_starts(bench, program: GraspProgram, config, wanted: dict[str, str]):
    """``on_part(X_OH, parts)`` for `graspopt.refine.refine_pose`: closed starts on the
    instructed parts; ``config`` is the `graspopt.refine.RefineConfig` (its ``antipodal_starts``
    and ``part_starts``).

    When the wanted contacts name two parts (a high-level instruction such as "thumb on the lid,
    the fingers on the body"), first ``config.antipodal_starts`` open-hand starts around
    antipodal pairs with one point on each part, the hand turned so that the fingers on each
    side of its closing axis (`graspopt.starts.HandFrame.finger_sides`) face the part they are
    asked to touch. Then, for each part, as many around antipodal pairs whose first point is on
    it, then ``config.part_starts`` surface starts spread over it (`part_starts`), their rolls
    ranked by the wanted contacts (`graspopt.attempt.start_score`). The pairs are drawn with a
    generator seeded by the proposal's palm position to the millimetre, so a proposal always gets
    the same ones and different proposals different ones.
    """
    from graspopt.attempt import start_score
    from graspopt.starts import AntipodalConfig, antipodal_starts

    score = start_score(bench, program.config.close_contact_m, wanted)
    antipodal = AntipodalConfig()
    frame = bench.hand_frame(antipodal.hand_samples)
    names = program.object.part_names

    def closed(found, label, closed_q=None):
        for rank, X_start in enumerate(found):
            yield f"{label} {rank}, closed", program.close(HandPose(X_start, program.spec.open_pose.copy()), closed_q)

    def on_part(X_OH: RigidTransform, parts: tuple[str, ...]):
        parts = tuple(part for part in parts if part in names)
        palm_O = palm_point_O(program, X_OH)
        seed = zlib.crc32(np.round(palm_O * 1000.0).astype(np.int64).tobytes() + "|".join(parts).encode())
        rng = np.random.default_rng(seed)
        masks = {part: bench.surface.labels == names.index(part) for part in parts}
        if len(parts) == 2:
            first, second = parts
            sides = dict(frame.finger_sides)
            agreement = sum(sides.get(f, 0.0) * ((part == second) - (part == first)) for f, part in wanted.items())
            signs = (1.0, -1.0) if agreement == 0 else (float(np.sign(agreement)),)
            found = antipodal_starts(frame, bench.surface, masks[first], program.object.mesh, rng, antipodal,
                                     count=config.antipodal_starts, second_mask=masks[second], signs=signs)
            yield from closed(found, f"antipodal pair across the {first} and {second}")
        for part in parts:
            pinch = _pinch_fingers(frame, wanted, part)
            own = bench.hand_frame(antipodal.hand_samples, pinch) if pinch else frame
            # A pinch wants both fingertips on the part (when it has such pairs); a whole hand may
            # reach past it.
            found = antipodal_starts(own, bench.surface, masks[part], program.object.mesh, rng, antipodal,
                                     count=config.antipodal_starts, second_mask=masks[part] if pinch else None)
            if pinch and len(found) < config.antipodal_starts:
                found += antipodal_starts(own, bench.surface, masks[part], program.object.mesh, rng, antipodal,
                                          count=config.antipodal_starts - len(found))
            label = f"{' and '.join(pinch)} pinch" if pinch else "antipodal pair"
            yield from closed(found, f"{label} on the {part}", program.pinch_pose(pinch) if pinch else None)
            yield from part_starts(program, X_OH, part, bench.surface, config.part_starts, score)

    return on_part


def _pinch_fingers(frame, wanted: dict[str, str], part: str) -> tuple[str, ...]:
    """The fingers asked to touch ``part`` when they are some, not all, of the hand's and face
    each other across its closing axis (a thumb-and-index pinch), sorted; else ()."""
    fingers = tuple(sorted(finger for finger, where in wanted.items() if part_matches(where, part)))
    sides = {dict(frame.finger_sides).get(finger, 0.0) for finger in fingers}
    return fingers if len(fingers) < len(frame.finger_sides) and {1.0, -1.0} <= sides else ()


def release_fingers(bench, program: GraspProgram, idle: set[str], then=None):
    """``prepare(pose)`` for `graspopt.refine.refine_pose` when the instruction keeps fingers off
    the object ("without the little finger"): those of ``idle`` that touch are opened (unless the
    opened pose would penetrate), then ``then(pose)`` if given (e.g. `release_off_part`)."""
    return _releasing(bench, program, lambda contacts: {a.finger for a in contacts} & set(idle), then)


def release_from_parts(bench, program: GraspProgram, parts: set[str], then=None):
    """``prepare(pose)`` for `graspopt.refine.refine_pose` when the instruction keeps the hand off
    some ``parts`` ("not by the blade"): the fingers with any contact on one of them are opened
    (unless the opened pose would penetrate), then ``then(pose)`` if given."""
    return _releasing(bench, program, lambda contacts: {a.finger for a in contacts if a.part in parts}, then)


def _releasing(bench, program: GraspProgram, chosen, then=None):
    """``prepare(pose)``: the fingers ``chosen(contacts)`` picks from the pose's contact annotations
    opened if clear (`_opened_if_clear`), then ``then(pose)`` if given."""

    def prepare(pose: HandPose) -> HandPose:
        fingers = chosen(bench.analyzer.contacts(pose.X_OH, pose.q)) & set(program.spec.fingers)
        pose = _opened_if_clear(program, pose, fingers)
        return then(pose) if then is not None else pose

    return prepare


def _opened_if_clear(program: GraspProgram, pose: HandPose, fingers: set[str]) -> HandPose:
    """``pose`` with ``fingers`` opened, or unchanged when there are none or the opened pose would penetrate."""
    if not fingers:
        return pose
    released = program.opened(pose, fingers)
    return released if program.min_distance(released, max_distance_m=0.01) >= 0.0 else pose


def release_off_part(bench, program: GraspProgram, part: str, other_parts: tuple[str, ...] = ()):
    """``prepare(pose)`` for `graspopt.refine.refine_pose` on a mid-level instruction (every finger on
    ``part``, or on one of ``other_parts`` when the instruction names several): the fingers whose
    contacts lie mostly on a part not asked for (`graspopt.metrics.finger_part_map`, as the
    acceptance rule reads them) are opened, so the projection keeps only the fingers on the asked
    parts; a pose whose opened fingers would penetrate is returned unchanged."""
    from graspopt.metrics import finger_part_map

    asked = {part, *other_parts}
    return _releasing(bench, program, lambda contacts: {
        finger for finger, where in finger_part_map(contacts).items() if where not in asked})
