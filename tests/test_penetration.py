"""Two-sided penetration: hand samples inside the object AND object samples inside the hand."""

import numpy as np
import pytest
import trimesh
from pydrake.geometry import Box, Capsule, Cylinder, SceneGraph, Sphere
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder

from graspopt import metrics, primitives
from graspopt.evaluate import GraspAnalyzer
from graspopt.hands import load_hand_spec
from graspopt.objects import load_object
from graspopt.verification import Verifier

SHAPES = [Box(0.03, 0.05, 0.02), Sphere(0.015), Capsule(0.01, 0.04), Cylinder(0.012, 0.03)]


def _drake_signed_distances(shape, points):
    """Reference: Drake's ComputeSignedDistanceToPoint on the same shape at the origin."""
    from pydrake.geometry import FramePoseVector, GeometryFrame, GeometryInstance, ProximityProperties

    builder = DiagramBuilder()
    scene_graph = builder.AddSystem(SceneGraph())
    source = scene_graph.RegisterSource("test")
    frame = scene_graph.RegisterFrame(source, GeometryFrame("shape"))
    instance = GeometryInstance(RigidTransform(), shape, "shape")
    instance.set_proximity_properties(ProximityProperties())
    scene_graph.RegisterGeometry(source, frame, instance)
    context = scene_graph.CreateDefaultContext()
    poses = FramePoseVector()
    poses.set_value(frame, RigidTransform())
    scene_graph.get_source_pose_port(source).FixValue(context, poses)
    query = scene_graph.get_query_output_port().Eval(context)
    return np.array([query.ComputeSignedDistanceToPoint(p, 1.0)[0].distance for p in points])


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: type(s).__name__)
def test_primitive_signed_distance_matches_drake_inside_and_outside(shape):
    points = np.random.default_rng(0).uniform(-0.03, 0.03, size=(400, 3))
    ours = primitives.signed_distance(shape, points)
    assert (ours < 0).sum() > 10 and (ours > 0).sum() > 10  # both sides are exercised
    np.testing.assert_allclose(ours, _drake_signed_distances(shape, points), atol=1e-9)


@pytest.fixture(scope="module")
def wall(tmp_path_factory):
    """A 4 mm wall, 10 x 10 cm, centred at O, normal along x."""
    path = tmp_path_factory.mktemp("wall") / "wall.obj"
    trimesh.creation.box((0.004, 0.10, 0.10)).export(path)
    return load_object(path)


def _palm_through_wall():
    """The Panda's hand-body box (0.063 x 0.204 x 0.058 m, centred 0.029 m along +z of H) centred
    on the wall: the wall's mid-plane cuts the palm, whose nearest face is 2.9 cm away."""
    return RigidTransform([0.0, 0.0, -0.029])


def test_object_wall_through_the_palm_is_penetration_the_hand_samples_miss(wall):
    spec = load_hand_spec("panda")
    analyzer = GraspAnalyzer(spec, wall)
    X_OH, q = _palm_through_wall(), spec.open_pose.copy()
    one_sided = metrics.penetration_depth_cm(analyzer.kinematics.sample_surface_points(X_OH, q), wall.mesh)
    measured = analyzer.measure(X_OH, q)
    assert one_sided <= 0.21  # the old measure: only the 2 mm half-thickness of the wall
    assert measured["penetration_hand_in_object_cm"] == pytest.approx(one_sided)
    # Known answer: wall points near the palm's centre are 2.9 cm - 2 mm from its nearest face.
    assert 2.4 <= measured["penetration_object_in_hand_cm"] <= 2.9
    assert measured["penetration_cm"] == measured["penetration_object_in_hand_cm"]


def test_the_start_limit_applies_to_the_object_inside_the_hand(wall):
    spec = load_hand_spec("panda")
    result = Verifier(spec, wall, "lift").verify(_palm_through_wall(), spec.open_pose.copy())
    assert not result.passed
    assert result.reason.startswith("penetrating at start") and "object in hand" in result.reason
    assert result.initial_penetration_object_in_hand_cm > 2.0 > result.initial_penetration_hand_in_object_cm


def test_a_hand_clear_of_the_object_has_no_penetration_either_way(wall):
    spec = load_hand_spec("panda")
    analyzer = GraspAnalyzer(spec, wall)
    penetration = analyzer.penetration(RigidTransform([0.0, 0.0, -0.2]), spec.open_pose.copy())
    assert penetration.hand_in_object_cm == 0.0 and penetration.object_in_hand_cm == 0.0
