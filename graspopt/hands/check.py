"""Checking a hand a user brings: everything the programs and the simulation will ask of its SDF
and spec, asked once, before any work starts, each fault as one `HandError` that says what to fix.

`check_hand` builds the hand's two plants (the simulation's discrete SAP plant, parsed from the
SDF file with its couplers; the optimisation's continuous plant, parsed from the SDF text without
them) and checks what a spec and an SDF can disagree on beyond names and limits
(`graspopt.hands.plant`): collision geometry the distance queries can use, units, and a hand that
collides with itself where it starts.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from graspopt.hands.kinematics import HandKinematics, _shape_area
from graspopt.hands.plant import add_hand_to_plant
from graspopt.hands.spec import SPEC_FILE, HandError, HandSpec

MAX_PRISMATIC_RANGE_M = 0.5  # no hand's finger slides farther; a larger range is a unit mistake (mm for m)
MAX_REVOLUTE_RANGE_RAD = 2 * np.pi + 1e-9


def check_hand(spec: HandSpec) -> HandKinematics:
    """The hand's kinematics, once every check passed.

    Raises:
        HandError: the SDF does not parse (a missing mesh, bad limits, XML), its plant and the spec
            disagree (joints, limits, links, couplings), a collision geometry is not a primitive
            (box, sphere, capsule, cylinder), a contact link has no collision geometry, a joint's
            range is implausible for metres and radians, or two links overlap at the open pose.
    """
    kinematics = HandKinematics(spec)  # the simulation's plant: the SDF file, couplers included
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
    add_hand_to_plant(plant, spec, allow_uncoupled=True)  # the program's plant: the SDF text, no couplers
    geometries = kinematics.collision_geometries()
    for link, shape, _ in geometries:
        try:
            _shape_area(shape)
        except HandError as error:
            raise HandError(f"{spec.sdf_path}: link '{link}': {error}; the distance queries need primitives "
                            "(a mesh may be a <visual>)") from None
    with_geometry = {link for link, _, _ in geometries}
    bare = sorted({c.link for c in spec.contact_candidates} - with_geometry)
    if bare:
        raise HandError(f"{spec.sdf_path}: contact link(s) {', '.join(bare)} have no <collision> geometry: they "
                        "would pass through objects unseen")
    for joint_spec in spec.joints:
        joint = kinematics.plant.GetJointByName(joint_spec.name, kinematics.model)
        span = joint_spec.upper - joint_spec.lower
        if joint.type_name() == "prismatic" and span > MAX_PRISMATIC_RANGE_M:
            raise HandError(f"{spec.folder / SPEC_FILE}: prismatic joint {joint_spec.name} moves {span:g} m; the SDF "
                            "and the spec are in metres (millimetres would be x 0.001)")
        if joint.type_name() == "revolute" and span > MAX_REVOLUTE_RANGE_RAD:
            raise HandError(f"{spec.folder / SPEC_FILE}: revolute joint {joint_spec.name} turns {span:g} rad; the "
                            "SDF and the spec are in radians (degrees would be x pi/180)")
    overlapping = kinematics.self_collisions(spec.open_pose)
    if overlapping:
        a, b, distance = min(overlapping, key=lambda pair: pair[2])
        raise HandError(f"{spec.folder / SPEC_FILE}: links {a} and {b} overlap by {-distance * 1000:.1f} mm at the "
                        "open pose; open it wider or filter the pair in the SDF (drake:collision_filter_group)")
    return kinematics
