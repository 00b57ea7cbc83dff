"""Known-answer tests for graspopt.metrics (signed distance, penetration, chamfer, annotation)."""

import numpy as np
import pytest
import trimesh
from scipy.spatial.distance import cdist

from graspopt.metrics import (
    ContactAnnotation,
    annotate_contacts,
    chamfer_distance_cm,
    contacts_match,
    contacts_on_part,
    finger_part_map,
    penetration_depth_cm,
    signed_distance_to_mesh,
)


def box_sdf(points: np.ndarray, half_extents: np.ndarray) -> np.ndarray:
    """Analytic signed distance of an origin-centred box, positive outside."""
    q = np.abs(points) - half_extents
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def brute_force_signed_distance(points: np.ndarray, mesh: trimesh.Trimesh) -> np.ndarray:
    """Reference: trimesh's point-triangle closest point against every face, sign by ray test."""
    triangles = np.asarray(mesh.triangles)
    distances = np.empty(len(points))
    for i, p in enumerate(points):
        closest = trimesh.triangles.closest_point(triangles, np.repeat(p[None], len(triangles), 0))
        distances[i] = np.linalg.norm(closest - p, axis=1).min()
    return np.where(mesh.contains(points), -distances, distances)


def test_signed_distance_to_box_matches_analytic_sdf():
    half = np.array([0.5, 0.5, 0.5])
    box = trimesh.creation.box(extents=2 * half)
    rng = np.random.default_rng(0)
    points = np.vstack([
        rng.uniform(-1.0, 1.0, size=(400, 3)),  # inside and outside, all Voronoi regions
        [[0.7, 0.7, 0.7], [0.7, 0.7, 0.0], [0.7, 0.0, 0.0]],  # vertex, edge, face regions
        [[0.5, 0.5, 0.5], [0.5, 0.5, 0.1], [0.5, 0.2, -0.3]],  # on a vertex, an edge, a face
        [[0.0, 0.0, 0.0], [0.49, 0.49, 0.49], [0.2, -0.1, 0.45]],  # inside
    ])
    signed = signed_distance_to_mesh(points, box)
    np.testing.assert_allclose(signed, box_sdf(points, half), atol=1e-6)
    assert signed[403:406] == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)
    assert signed[406] == pytest.approx(-0.5) and signed[408] == pytest.approx(-0.05)


def test_signed_distance_to_sphere_within_mesh_resolution():
    radius = 0.05
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=radius)
    # The mesh lies between its inscribed radius (closest face plane) and the true radius.
    resolution = radius - np.abs(np.einsum("ij,ij->i", sphere.face_normals,
                                           sphere.triangles[:, 0])).min()
    rng = np.random.default_rng(1)
    directions = rng.normal(size=(300, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    radii = rng.uniform(0.0, 2.5 * radius, size=(300, 1))
    points = directions * radii
    signed = signed_distance_to_mesh(points, sphere)
    analytic = radii[:, 0] - radius
    np.testing.assert_allclose(signed, analytic, atol=resolution + 1e-12)
    clear = np.abs(analytic) > resolution
    assert np.all(np.sign(signed[clear]) == np.sign(analytic[clear]))
    # Mesh vertices lie on the surface.
    assert np.abs(signed_distance_to_mesh(sphere.vertices[:20], sphere)).max() < 1e-12


def test_signed_distance_matches_brute_force_reference_on_a_nonconvex_mesh():
    # An L-shaped union of two boxes: non-convex, with concave edges.
    mesh = trimesh.boolean.union([
        trimesh.creation.box(extents=[0.10, 0.04, 0.04]),
        trimesh.creation.box(extents=[0.04, 0.04, 0.10],
                             transform=trimesh.transformations.translation_matrix([0.03, 0, 0.03])),
    ], engine="manifold")
    assert mesh.is_watertight
    rng = np.random.default_rng(2)
    surface, _ = trimesh.sample.sample_surface(mesh, 150, seed=2)
    offsets = rng.normal(size=(150, 3))
    offsets *= rng.uniform(0.0005, 0.006, size=(150, 1)) / np.linalg.norm(offsets, axis=1)[:, None]
    concave_edge = np.array([0.01, 0.0, 0.02])  # where the two boxes meet (inner corner line)
    points = np.vstack([surface + offsets, concave_edge + offsets[:40] * 0.5])
    assert 0.3 < mesh.contains(points).mean() < 0.7  # both sides are exercised
    signed = signed_distance_to_mesh(points, mesh)
    reference = brute_force_signed_distance(points, mesh)
    away = np.abs(reference) > 1e-6  # the ray-parity reference is unreliable on the surface
    np.testing.assert_allclose(signed[away], reference[away], atol=1e-9)


def test_signed_distance_sign_is_right_near_sharp_edges_and_vertices():
    # A thin wedge (acute dihedral angles): outside points in an edge's or vertex's Voronoi region
    # can have a NEGATIVE dot product with the normal of one of the tied closest faces, so the
    # sign must come from the feature's pseudo-normal, not from an arbitrary closest face.
    wedge = trimesh.convex.convex_hull(np.array([
        [0, 0, 0], [0.1, 0, 0], [0, 0.01, 0], [0.1, 0.01, 0],
        [0, 0.005, 0.06], [0.1, 0.005, 0.06]]))
    rng = np.random.default_rng(5)
    points = rng.uniform([-0.02, -0.02, -0.02], [0.12, 0.03, 0.08], size=(400, 3))
    signed = signed_distance_to_mesh(points, wedge)
    reference = brute_force_signed_distance(points, wedge)
    np.testing.assert_allclose(signed, reference, atol=1e-9)


def test_signed_distance_rejects_nan():
    with pytest.raises(ValueError, match="NaN"):
        signed_distance_to_mesh(np.array([[np.nan, 0, 0]]), trimesh.creation.box())


def test_penetration_of_points_pushed_into_a_box_face():
    box = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    y, z = np.meshgrid(np.linspace(-0.03, 0.03, 7), np.linspace(-0.03, 0.03, 7))
    face_patch = np.stack([np.full(y.size, 0.05), y.ravel(), z.ravel()], axis=1)
    pushed = face_patch - np.array([0.015, 0.0, 0.0])  # 1.5 cm into the +x face
    outside = face_patch + np.array([0.01, 0.0, 0.0])
    assert penetration_depth_cm(np.vstack([pushed, outside]), box) == pytest.approx(1.5, abs=1e-9)
    assert penetration_depth_cm(outside, box) == 0.0
    assert penetration_depth_cm(np.zeros((0, 3)), box) == 0.0


def test_chamfer_of_identical_clouds_is_zero():
    cloud = np.random.default_rng(3).normal(size=(200, 3)) * 0.05
    assert chamfer_distance_cm(cloud, cloud) == 0.0
    assert chamfer_distance_cm(cloud, cloud, squared=False) == 0.0


def test_chamfer_of_sparse_grid_shifted_by_one_centimetre():
    # Grid spacing 10 cm >> shift, so every nearest neighbour is the shifted copy (1 cm away).
    axis = np.arange(4) * 0.10
    grid = np.stack(np.meshgrid(axis, axis, axis), axis=-1).reshape(-1, 3)
    shifted = grid + np.array([0.0, 0.01, 0.0])
    assert chamfer_distance_cm(grid, shifted) == pytest.approx(2.0)  # 1 cm^2 + 1 cm^2
    assert chamfer_distance_cm(grid, shifted, squared=False) == pytest.approx(2.0)  # 1 + 1 cm
    shifted_2cm = grid + np.array([0.02, 0.0, 0.0])
    assert chamfer_distance_cm(grid, shifted_2cm) == pytest.approx(8.0)
    assert chamfer_distance_cm(grid, shifted_2cm, squared=False) == pytest.approx(4.0)


def test_chamfer_matches_brute_force_reference():
    rng = np.random.default_rng(4)
    a, b = rng.normal(size=(120, 3)) * 0.05, rng.normal(size=(80, 3)) * 0.05 + 0.01
    d = cdist(a * 100, b * 100)
    assert chamfer_distance_cm(a, b) == pytest.approx(
        (d.min(1) ** 2).mean() + (d.min(0) ** 2).mean(), rel=1e-12)
    assert chamfer_distance_cm(a, b, squared=False) == pytest.approx(
        d.min(1).mean() + d.min(0).mean(), rel=1e-12)
    assert chamfer_distance_cm(a, b) == pytest.approx(chamfer_distance_cm(b, a), rel=1e-12)


# Two stacked boxes: a base (part 0, "body") and a narrower top block (part 1, "handle").
BASE_HALF = np.array([0.03, 0.03, 0.03])  # centred at z = -0.03
TOP_HALF = np.array([0.015, 0.015, 0.02])  # centred at z = +0.02


def two_part_mesh() -> tuple[trimesh.Trimesh, np.ndarray]:
    base = trimesh.creation.box(extents=2 * BASE_HALF,
                                transform=trimesh.transformations.translation_matrix([0, 0, -0.03]))
    top = trimesh.creation.box(extents=2 * TOP_HALF,
                               transform=trimesh.transformations.translation_matrix([0, 0, 0.02]))
    mesh = trimesh.util.concatenate([base, top])
    labels = np.r_[np.zeros(len(base.faces), dtype=int), np.ones(len(top.faces), dtype=int)]
    return mesh, labels


def patch(center, normal_axis: int, offset_m: float) -> np.ndarray:
    """A 3x3 grid of link samples 4 mm apart, `offset_m` outside the face at `center`."""
    center = np.asarray(center, dtype=float)
    tangent_axes = [a for a in range(3) if a != normal_axis]
    points = []
    for u in (-0.002, 0.0, 0.002):
        for v in (-0.002, 0.0, 0.002):
            p = center.copy()
            p[tangent_axes[0]] += u
            p[tangent_axes[1]] += v
            points.append(p)
    points = np.array(points)
    points[:, normal_axis] += offset_m * np.sign(center[normal_axis])
    return points


LINK_FINGERS = {"thumb_tip": "thumb", "index_tip": "index", "middle_tip": "middle",
                "ring_tip": "ring", "ring_middle": "ring"}


def link_samples() -> dict[str, np.ndarray]:
    thumb = patch([0.015, 0, 0.02], 0, 0.001)  # 1 mm off the handle's +x face
    thumb[4] -= [0.0005, 0, 0]  # the centre sample is the closest (0.5 mm); it decides
    return {
        "thumb_tip": thumb,
        "index_tip": patch([-0.03, 0, -0.03], 0, 0.0015),  # 1.5 mm off the body's -x face
        "middle_tip": patch([0, 0.03, -0.03], 1, 0.005),  # 5 mm away: not a contact
        "ring_tip": patch([0, -0.03, -0.02], 1, -0.001),  # 1 mm into the body's -y face
        "ring_middle": patch([0, -0.015, 0.02], 1, 0.0),  # on the handle's -y face
    }


def test_annotation_finds_parts_fingers_normals_and_distances():
    mesh, labels = two_part_mesh()
    annotations = annotate_contacts(link_samples(), LINK_FINGERS, mesh, labels,
                                    ["body", "handle"], threshold_m=0.002)
    by_link = {a.link: a for a in annotations}
    assert set(by_link) == {"thumb_tip", "index_tip", "ring_tip", "ring_middle"}
    thumb = by_link["thumb_tip"]
    assert (thumb.finger, thumb.part) == ("thumb", "handle")
    np.testing.assert_allclose(thumb.normal_O, [1, 0, 0], atol=1e-12)
    assert thumb.distance_m == pytest.approx(0.0005)
    np.testing.assert_allclose(thumb.point_O, [0.015, 0.0, 0.02], atol=1e-12)
    index = by_link["index_tip"]
    assert (index.finger, index.part, index.distance_m) == ("index", "body", pytest.approx(0.0015))
    np.testing.assert_allclose(index.normal_O, [-1, 0, 0], atol=1e-12)
    ring = by_link["ring_tip"]
    assert (ring.part, ring.distance_m) == ("body", pytest.approx(-0.001))
    np.testing.assert_allclose(ring.normal_O, [0, -1, 0], atol=1e-12)
    assert by_link["ring_middle"].part == "handle"
    assert by_link["ring_middle"].distance_m == pytest.approx(0.0, abs=1e-12)


def test_annotation_respects_the_threshold():
    mesh, labels = two_part_mesh()
    samples = {"middle_tip": link_samples()["middle_tip"]}  # 5 mm from the body
    assert annotate_contacts(samples, LINK_FINGERS, mesh, labels, ["body", "handle"],
                             threshold_m=0.0049) == []
    found = annotate_contacts(samples, LINK_FINGERS, mesh, labels, {0: "body", 1: "handle"},
                              threshold_m=0.0051)
    assert [(a.link, a.part) for a in found] == [("middle_tip", "body")]


def test_annotation_rejects_links_without_finger_and_bad_labels():
    mesh, labels = two_part_mesh()
    with pytest.raises(ValueError, match="without a finger"):
        annotate_contacts({"palm": np.zeros((1, 3))}, LINK_FINGERS, mesh, labels, ["a", "b"])
    with pytest.raises(ValueError, match="face_labels"):
        annotate_contacts(link_samples(), LINK_FINGERS, mesh, labels[:-1], ["a", "b"])


def annotation(finger: str, part: str, distance_m: float = 0.0) -> ContactAnnotation:
    return ContactAnnotation(link="", finger=finger, part=part, point_O=np.zeros(3),
                             normal_O=np.array([0.0, 0.0, 1.0]), distance_m=distance_m)


def test_finger_part_map_takes_the_majority_part():
    annotations = [annotation("index", "handle"), annotation("index", "handle"),
                   annotation("index", "body"), annotation("thumb", "body"),
                   annotation("ring", "handle", 0.001), annotation("ring", "body", -0.001)]
    # ring: a tie, broken by the deepest contact (body, -1 mm).
    assert finger_part_map(annotations) == {"index": "handle", "thumb": "body", "ring": "body"}


def test_contacts_on_part_and_contacts_match():
    on_handle = [annotation("index", "handle"), annotation("thumb", "handle")]
    mixed = on_handle + [annotation("middle", "body")]
    assert contacts_on_part(on_handle, "handle")
    assert not contacts_on_part(mixed, "handle")
    assert not contacts_on_part([], "handle")
    assert contacts_match(mixed, {"index": "handle", "middle": "body"})
    assert not contacts_match(mixed, {"middle": "handle"})
    assert not contacts_match(mixed, {"ring": "body"})  # a required finger without contact
    assert contacts_match(mixed, {})


def test_annotation_end_to_end_with_the_two_part_mesh():
    mesh, labels = two_part_mesh()
    annotations = annotate_contacts(link_samples(), LINK_FINGERS, mesh, labels, ["body", "handle"])
    mapping = finger_part_map(annotations)
    assert mapping == {"thumb": "handle", "index": "body", "ring": "body"}  # tie -> deepest
    assert contacts_match(annotations, {"thumb": "handle", "index": "body"})
    assert not contacts_on_part(annotations, "handle")


# ----------------------------------------------------------------------------- force-closure contacts


def _pads_on_a_box(gap_m: float = 0.0005):
    """A 6 cm box and two 4 x 4 cm pads lying flat on its +-x faces (``gap_m`` off them), their
    witness points at opposite corners of the overlap, as Drake may return for face-on-face pairs."""
    import trimesh

    from graspopt.metrics import ContactAnnotation

    box = trimesh.creation.box((0.06, 0.06, 0.06))
    grid = np.stack(np.meshgrid(np.linspace(-0.02, 0.02, 9), np.linspace(-0.02, 0.02, 9)), -1).reshape(-1, 2)
    pads = {link: np.column_stack([np.full(len(grid), side * (0.03 + gap_m)), grid])
            for link, side in (("left", 1.0), ("right", -1.0))}
    annotations = [ContactAnnotation(link, link, "body", np.array([side * 0.03, corner, corner]),
                                     np.array([side, 0.0, 0.0]), gap_m)
                   for link, side, corner in (("left", 1.0, 0.02), ("right", -1.0, -0.02))]
    return box, pads, annotations


def test_pads_squarely_on_opposite_faces_are_in_force_closure_over_their_regions():
    from graspopt.evaluate import patch_contacts, region_contacts
    from graspopt.force_closure import ForceClosureConfig, evaluate_force_closure

    box, pads, annotations = _pads_on_a_box()
    config = ForceClosureConfig(friction=0.6)
    witnesses = evaluate_force_closure(patch_contacts(annotations), config, center_O=np.zeros(3))
    assert witnesses.epsilon == 0.0  # the corners' connecting line (43 deg off the normals) leaves both cones
    regions = region_contacts(pads, box, annotations, threshold_m=0.002)
    assert {c.link for c in regions} == {"left", "right"} and len(regions) == 6
    assert all(abs(abs(c.point_O[0]) - 0.03) < 1e-9 for c in regions)  # on the faces, not on the pads
    side = {"left": 0.03, "right": -0.03}
    assert all(abs(c.point_O[0] - side[c.link]) < 1e-9 for c in regions)  # each link's points on its own face
    closure = evaluate_force_closure(patch_contacts(annotations) + regions, config, center_O=np.zeros(3))
    assert closure.epsilon > 0.0 and closure.residual < witnesses.residual


def test_a_pad_beyond_the_contact_threshold_adds_no_region():
    from graspopt.evaluate import region_contacts

    box, pads, annotations = _pads_on_a_box(gap_m=0.003)
    assert region_contacts(pads, box, annotations, threshold_m=0.002) == []
    assert region_contacts(pads, box, [], threshold_m=0.002) == []


def test_a_stored_panda_grasp_squarely_across_a_box_is_measured_in_force_closure():
    from pathlib import Path

    from graspopt.dataset import load_records
    from graspopt.scenecache import get_scene_cache

    dataset = Path(__file__).parents[1] / "data" / "multigraspset_mini"
    record = next(r for r in load_records(dataset, hand="panda") if r.record_id == "panda-box-s0-40f62c32-b0000-a04")
    assert record.metrics["epsilon"] == 0.0  # as the dataset build measured it, on witness patches alone
    cache = get_scene_cache("panda", record.object)
    measured = cache.analyzer.measure(record.X_OH(), cache.spec.joint_vector(record.joints))
    normals = {c["finger"]: np.array(c["normal_O"]) for c in measured["contact_details"]}
    assert normals["left"] @ normals["right"] < -0.99  # the pads sit on opposite faces
    assert measured["epsilon"] > 0.0
