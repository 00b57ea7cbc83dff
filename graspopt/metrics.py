"""Geometric grasp metrics: signed distance to a mesh, penetration depth, chamfer distance, and
contact annotation (which finger touches which object part).

All inputs are in the object frame O, in metres; the names ending in `_cm` return centimetres.
Signed distances here are POSITIVE OUTSIDE and NEGATIVE INSIDE the object (the opposite of
`trimesh.proximity.signed_distance`, which is positive inside).
"""

from __future__ import annotations

import itertools
import weakref
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree

_PAIR_CHUNK = 200_000  # point-triangle pairs evaluated per vectorised batch (bounds memory)


def _closest_points_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
                                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest point on triangles (a, b, c) to points p, all (M, 3) (Ericson, RTCD 5.1.5).

    Returns:
        closest (M, 3), barycentric weights (M, 3) of the closest point, and the Voronoi feature
        (M,) int: 0-2 vertex a/b/c, 3 edge ab, 4 edge bc, 5 edge ca, 6 face interior.
    """
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2

    m = len(p)
    bary = np.empty((m, 3))
    feature = np.full(m, -1, dtype=np.int64)
    tiny = 1e-300

    def assign(mask: np.ndarray, weights: np.ndarray, code: int) -> None:
        mask = mask & (feature < 0)  # first matching region wins, as in the scalar algorithm
        bary[mask] = weights[mask]
        feature[mask] = code

    ones, zeros = np.ones(m), np.zeros(m)
    assign((d1 <= 0) & (d2 <= 0), np.stack([ones, zeros, zeros], 1), 0)
    assign((d3 >= 0) & (d4 <= d3), np.stack([zeros, ones, zeros], 1), 1)
    v = d1 / np.where(np.abs(d1 - d3) > tiny, d1 - d3, tiny)
    assign((vc <= 0) & (d1 >= 0) & (d3 <= 0), np.stack([1 - v, v, zeros], 1), 3)
    assign((d6 >= 0) & (d5 <= d6), np.stack([zeros, zeros, ones], 1), 2)
    w = d2 / np.where(np.abs(d2 - d6) > tiny, d2 - d6, tiny)
    assign((vb <= 0) & (d2 >= 0) & (d6 <= 0), np.stack([1 - w, zeros, w], 1), 5)
    e43, e56 = d4 - d3, d5 - d6
    w = e43 / np.where(np.abs(e43 + e56) > tiny, e43 + e56, tiny)
    assign((va <= 0) & (e43 >= 0) & (e56 >= 0), np.stack([zeros, 1 - w, w], 1), 4)
    denom = va + vb + vc
    denom = np.where(np.abs(denom) > tiny, denom, tiny)
    v, w = vb / denom, vc / denom
    assign(np.ones(m, dtype=bool), np.stack([1 - v - w, v, w], 1), 6)
    closest = bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c
    return closest, bary, feature


@dataclass(frozen=True)
class _MeshQuery:
    """Closest-point result for a batch of points (internal)."""

    signed_distance: np.ndarray  # (N,) positive outside
    closest_O: np.ndarray  # (N, 3)
    face: np.ndarray  # (N,) index of the closest triangle


def _pseudo_normals(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Face normals (F, 3), per-face-edge pseudo-normals (F, 3, 3) for edges ab, bc, ca and
    angle-weighted vertex pseudo-normals (V, 3) (Baerentzen & Aanaes 2005)."""
    face_normals = np.asarray(mesh.face_normals)
    # faces_unique_edges[f] indexes edges (v0,v1), (v1,v2), (v2,v0) of face f.
    edge_index = np.asarray(mesh.faces_unique_edges)
    edge_normals = np.zeros((len(mesh.edges_unique), 3))
    np.add.at(edge_normals, edge_index.ravel(), np.repeat(face_normals, 3, axis=0))
    vertex_normals = np.zeros((len(mesh.vertices), 3))
    np.add.at(vertex_normals, np.asarray(mesh.faces).ravel(),
              (np.asarray(mesh.face_angles)[:, :, None] * face_normals[:, None, :]).reshape(-1, 3))
    return face_normals, edge_normals[edge_index], vertex_normals


@dataclass(frozen=True)
class _MeshIndex:
    """What `_query_mesh` needs of a mesh, computed once per mesh object (internal)."""

    triangles: np.ndarray  # (F, 3, 3)
    centroids: np.ndarray  # (F, 3)
    radii: np.ndarray  # (F,) circumradius about the centroid
    tree: cKDTree
    pseudo_normals: tuple[np.ndarray, np.ndarray, np.ndarray]


# Synthesis queries the same object mesh many times per attempt; build its index once.
# Assumes: meshes are not mutated in place after their first query.
_MESH_INDEX: "weakref.WeakKeyDictionary[trimesh.Trimesh, _MeshIndex]" = weakref.WeakKeyDictionary()


def _mesh_index(mesh: trimesh.Trimesh) -> _MeshIndex:
    index = _MESH_INDEX.get(mesh)
    if index is None:
        triangles = np.asarray(mesh.triangles)
        centroids = triangles.mean(axis=1)
        radii = np.linalg.norm(triangles - centroids[:, None, :], axis=2).max(axis=1)
        index = _MeshIndex(triangles, centroids, radii, cKDTree(centroids), _pseudo_normals(mesh))
        _MESH_INDEX[mesh] = index
    return index


def _query_mesh(points_O: np.ndarray, mesh: trimesh.Trimesh) -> _MeshQuery:
    """Exact closest points on the mesh triangles and the signed distance of each point.

    Candidate triangles are pruned with a KD-tree on triangle centroids: a triangle whose
    centroid is farther than (best distance so far + its circumradius about the centroid) cannot
    be closer, so the result is exact, not approximate.
    """
    points = np.asarray(points_O, dtype=float).reshape(-1, 3)
    if not np.isfinite(points).all():
        raise ValueError("points_O contains NaN or inf")
    if len(mesh.faces) == 0:
        raise ValueError("mesh has no faces")
    index = _mesh_index(mesh)
    triangles, centroids, radii, tree = index.triangles, index.centroids, index.radii, index.tree
    n = len(points)

    # Upper bound from the k triangles with the nearest centroids.
    k = min(4, len(triangles))
    _, seed_faces = tree.query(points, k=k)
    seed_faces = seed_faces.reshape(n, k)
    seed_points = np.repeat(points, k, axis=0)
    flat = seed_faces.ravel()
    closest, _, _ = _closest_points_on_triangles(
        seed_points, triangles[flat, 0], triangles[flat, 1], triangles[flat, 2])
    upper = np.linalg.norm(closest - seed_points, axis=1).reshape(n, k).min(axis=1)

    # All triangles that may beat the bound.
    candidates = tree.query_ball_point(points, upper + radii.max() + 1e-12)
    counts = np.fromiter((len(c) for c in candidates), dtype=np.int64, count=n)
    pair_point = np.repeat(np.arange(n), counts)
    pair_face = np.fromiter(itertools.chain.from_iterable(candidates), dtype=np.int64,
                            count=int(counts.sum()))
    keep = (np.linalg.norm(centroids[pair_face] - points[pair_point], axis=1) - radii[pair_face]
            <= upper[pair_point] + 1e-12)
    pair_point, pair_face = pair_point[keep], pair_face[keep]

    best = np.full(n, np.inf)
    best_face = np.zeros(n, dtype=np.int64)
    best_closest = np.zeros((n, 3))
    best_feature = np.zeros(n, dtype=np.int64)
    for start in range(0, len(pair_point), _PAIR_CHUNK):
        pp, ff = pair_point[start:start + _PAIR_CHUNK], pair_face[start:start + _PAIR_CHUNK]
        cc, _, feat = _closest_points_on_triangles(
            points[pp], triangles[ff, 0], triangles[ff, 1], triangles[ff, 2])
        dist = np.linalg.norm(cc - points[pp], axis=1)
        # Per-point minimum within the chunk: sort by (point, distance), take the first of each.
        order = np.lexsort((dist, pp))
        first = order[np.r_[True, pp[order][1:] != pp[order][:-1]]]
        better = dist[first] < best[pp[first]]
        idx = pp[first][better]
        best[idx] = dist[first][better]
        best_face[idx] = ff[first][better]
        best_closest[idx] = cc[first][better]
        best_feature[idx] = feat[first][better]

    # Sign from the pseudo-normal of the closest feature (exact for closed, outward-oriented,
    # manifold meshes): outside iff (p - closest) . pseudo_normal > 0.
    face_normals, face_edge_normals, vertex_normals = index.pseudo_normals
    pseudo = face_normals[best_face].copy()
    on_vertex = best_feature <= 2
    pseudo[on_vertex] = vertex_normals[np.asarray(mesh.faces)[best_face[on_vertex],
                                                              best_feature[on_vertex]]]
    on_edge = (best_feature >= 3) & (best_feature <= 5)
    pseudo[on_edge] = face_edge_normals[best_face[on_edge], best_feature[on_edge] - 3]
    side = np.einsum("ij,ij->i", points - best_closest, pseudo)
    signed = np.where(side < 0, -best, best)
    return _MeshQuery(signed_distance=signed, closest_O=best_closest, face=best_face)


try:  # libigl's compiled AABB query: the same values (to ~1e-17 m) about 15x faster than `_query_mesh`
    import igl as _igl
except ImportError:  # pragma: no cover - libigl is pinned in requirements.lock; the exact path stays
    _igl = None

_IGL_ARRAYS: "weakref.WeakKeyDictionary[trimesh.Trimesh, tuple[np.ndarray, np.ndarray]]" = weakref.WeakKeyDictionary()


def _signed_distance_igl(points: np.ndarray, mesh: trimesh.Trimesh) -> np.ndarray:
    """Signed distance (N,) m, positive outside, by libigl with the pseudo-normal sign (the
    same test as `_query_mesh`); vertices and faces are converted once per mesh."""
    arrays = _IGL_ARRAYS.get(mesh)
    if arrays is None:
        arrays = (np.ascontiguousarray(mesh.vertices, dtype=np.float64),
                  np.ascontiguousarray(mesh.faces, dtype=np.int64))
        _IGL_ARRAYS[mesh] = arrays
    signed, _, _, _ = _igl.signed_distance(points, *arrays, _igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)
    return np.asarray(signed, dtype=np.float64)


def signed_distance_to_mesh(points_O: np.ndarray, mesh: trimesh.Trimesh) -> np.ndarray:
    """Exact signed distance of points to a triangle mesh: positive outside, negative inside.

    The magnitude is the distance to the closest point on the triangles; the sign comes from the
    angle-weighted pseudo-normal of the closest feature (face, edge or vertex). This is the
    opposite sign convention of `trimesh.proximity.signed_distance` (positive inside).

    Assumes: the mesh is closed and consistently oriented with outward normals (as trimesh
    objects from watertight files are); for open meshes the sign is only locally meaningful.

    Args:
        points_O: (N, 3) points in O, metres.
        mesh: the object mesh in O.

    Returns:
        (N,) signed distances in metres.

    Backend: libigl's ``signed_distance`` (pseudo-normal sign) when it is installed, otherwise
    `_query_mesh`; tests/test_metrics.py checks that they agree to 1e-9 m with the same sign.
    """
    if _igl is None:
        return _query_mesh(points_O, mesh).signed_distance
    points = np.ascontiguousarray(np.asarray(points_O, dtype=float).reshape(-1, 3))
    if not np.isfinite(points).all():
        raise ValueError("points_O contains NaN or inf")
    if len(mesh.faces) == 0:
        raise ValueError("mesh has no faces")
    if len(points) == 0:
        return np.zeros(0)
    return _signed_distance_igl(points, mesh)


def closest_surface_points(points_O: np.ndarray, mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance (N,) m, closest surface point (N, 3) in O and closest face index (N,)."""
    result = _query_mesh(points_O, mesh)
    return result.signed_distance, result.closest_O, result.face


def penetration_depth_cm(hand_points_O: np.ndarray, mesh: trimesh.Trimesh) -> float:
    """Deepest penetration of hand surface samples into the object, in centimetres.

    Args:
        hand_points_O: (N, 3) samples of the hand surface in O, metres.
        mesh: the object mesh in O (closed).

    Returns:
        max over samples of max(0, -signed distance) * 100; 0 if no sample is inside.
    """
    points = np.asarray(hand_points_O, dtype=float).reshape(-1, 3)
    if len(points) == 0:
        return 0.0
    return float(max(0.0, -signed_distance_to_mesh(points, mesh).min()) * 100.0)


@dataclass(frozen=True)
class Penetration:
    """Two-sided penetration of a grasp, in centimetres.

    Attributes:
        hand_in_object_cm: deepest hand surface sample inside the object (against the real mesh).
        object_in_hand_cm: deepest object surface sample (or mesh vertex) inside the hand's
            collision primitives. A grasp with the object's wall through the palm shows up here,
            and only here, when no hand sample happens to fall inside the wall.
    """

    hand_in_object_cm: float
    object_in_hand_cm: float

    @property
    def cm(self) -> float:
        """The penetration of the grasp: the larger of the two sides."""
        return max(self.hand_in_object_cm, self.object_in_hand_cm)


OBJECT_PROBE_SAMPLES = 4096  # area-weighted object surface samples of the object-in-hand test
_PROBES: "weakref.WeakKeyDictionary[trimesh.Trimesh, np.ndarray]" = weakref.WeakKeyDictionary()


def object_probe_points(mesh: trimesh.Trimesh) -> np.ndarray:
    """The object points the object-in-hand test checks: ``OBJECT_PROBE_SAMPLES`` seeded
    area-weighted surface samples plus every mesh vertex; (M, 3) in O, metres. Cached per mesh.

    Vertices catch sharp edges and corners poking into the hand; the samples catch flat faces
    crossing it.
    """
    probes = _PROBES.get(mesh)
    if probes is None:
        samples, _ = trimesh.sample.sample_surface(mesh, OBJECT_PROBE_SAMPLES, seed=0)
        probes = np.vstack([np.asarray(samples, float), np.asarray(mesh.vertices, float)])
        _PROBES[mesh] = probes
    return probes


def object_in_hand_depth_cm(object_points_O: np.ndarray, primitives) -> float:
    """Deepest of ``object_points_O`` (N, 3) in O, metres, inside the posed hand primitives
    (`graspopt.primitives.PosedPrimitive`), in centimetres; 0 if none is inside."""
    from graspopt.primitives import depth_inside

    points = np.asarray(object_points_O, dtype=float).reshape(-1, 3)
    if len(points) == 0 or not primitives:
        return 0.0
    return float(depth_inside(primitives, points).max() * 100.0)


def two_sided_penetration(hand_points_O: np.ndarray, mesh: trimesh.Trimesh, object_points_O: np.ndarray,
                          primitives) -> Penetration:
    """Both halves of the penetration measure (see `Penetration`).

    Args:
        hand_points_O: (N, 3) samples of the posed hand's surface in O, metres.
        mesh: the object mesh in O (closed).
        object_points_O: (M, 3) samples of the object's surface (and its vertices) in O, metres.
        primitives: the posed hand collision primitives.
    """
    return Penetration(penetration_depth_cm(hand_points_O, mesh), object_in_hand_depth_cm(object_points_O, primitives))


def grasp_penetration(kinematics, X_OH, q: np.ndarray, mesh: trimesh.Trimesh) -> Penetration:
    """Two-sided penetration of a hand posed at (X_OH, q) against ``mesh``: the hand's 512 surface
    samples and its collision primitives from ``kinematics`` (`graspopt.hands.HandKinematics`),
    the object's probe points (`object_probe_points`)."""
    return two_sided_penetration(kinematics.sample_surface_points(X_OH, q), mesh, object_probe_points(mesh),
                                 kinematics.posed_primitives(X_OH, q))


def chamfer_distance_cm(points_a: np.ndarray, points_b: np.ndarray, squared: bool = True
                        ) -> float:
    """Symmetric chamfer distance between two point clouds given in metres.

    chamfer = mean_a min_b d(a, b)^s + mean_b min_a d(a, b)^s, with distances in centimetres.
    `squared=True` (default) is PyTorch3D's `chamfer_distance` (point_reduction="mean",
    batch_reduction="mean") applied to clouds in centimetres and is in cm^2;
    `squared=False` sums the two mean (unsquared) nearest-neighbour distances and is in cm.

    Args:
        points_a: (N, 3) metres.
        points_b: (M, 3) metres.
        squared: square the nearest-neighbour distances before averaging.

    Returns:
        The chamfer distance (cm^2 if squared, else cm).
    """
    a = np.asarray(points_a, dtype=float).reshape(-1, 3) * 100.0
    b = np.asarray(points_b, dtype=float).reshape(-1, 3) * 100.0
    if len(a) == 0 or len(b) == 0:
        raise ValueError("chamfer distance needs two non-empty point clouds")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError("point clouds contain NaN or inf")
    d_ab, _ = cKDTree(b).query(a)
    d_ba, _ = cKDTree(a).query(b)
    power = 2 if squared else 1
    return float(np.mean(d_ab ** power) + np.mean(d_ba ** power))


@dataclass(frozen=True, eq=False)
class ContactAnnotation:
    """One link-object contact.

    Attributes:
        link: hand link name.
        finger: finger the link belongs to (from the hand spec).
        part: name of the object part of the closest face.
        point_O: (3,) closest point on the object surface, O, metres.
        normal_O: (3,) outward unit normal of the closest object face, O.
        distance_m: signed distance of the link's closest sample (negative = penetrating).
    """

    link: str
    finger: str
    part: str
    point_O: np.ndarray
    normal_O: np.ndarray
    distance_m: float


def annotate_contacts(link_points: Mapping[str, np.ndarray], link_fingers: Mapping[str, str],
                      mesh: trimesh.Trimesh, face_labels: np.ndarray,
                      part_names: Sequence[str] | Mapping[int, str],
                      threshold_m: float = 0.002) -> list[ContactAnnotation]:
    """Which links touch the object, and on which part.

    For each link, the surface sample with the smallest signed distance is the candidate; it is a
    contact if that distance is <= threshold_m (penetration counts). The contact lies on the part
    of the closest object face and carries that face's outward normal.

    Args:
        link_points: link name -> (K, 3) samples of the link surface in O, metres.
        link_fingers: link name -> finger name; must cover every link in link_points.
        mesh: object mesh in O (closed, outward normals).
        face_labels: (F,) integer part label of each mesh face.
        part_names: label -> part name (a sequence indexed by label or a mapping).
        threshold_m: contact distance threshold, metres.

    Returns:
        Contacts in the order of link_points.

    Raises:
        ValueError: on a link without a finger, or face_labels of the wrong length.
    """
    face_labels = np.asarray(face_labels).reshape(-1)
    if len(face_labels) != len(mesh.faces):
        raise ValueError(f"face_labels has {len(face_labels)} entries, mesh has "
                         f"{len(mesh.faces)} faces")
    missing = [link for link in link_points if link not in link_fingers]
    if missing:
        raise ValueError(f"links without a finger in link_fingers: {missing}")
    links = [link for link in link_points if len(np.asarray(link_points[link]).reshape(-1, 3))]
    if not links:
        return []
    arrays = [np.asarray(link_points[link], dtype=float).reshape(-1, 3) for link in links]
    query = _query_mesh(np.concatenate(arrays), mesh)  # one batched query for all links
    face_normals = np.asarray(mesh.face_normals)
    annotations = []
    start = 0
    for link, samples in zip(links, arrays):
        segment = slice(start, start + len(samples))
        start += len(samples)
        i = segment.start + int(np.argmin(query.signed_distance[segment]))
        distance = float(query.signed_distance[i])
        if distance > threshold_m:
            continue
        face = int(query.face[i])
        annotations.append(ContactAnnotation(
            link=link, finger=link_fingers[link], part=part_names[int(face_labels[face])],
            point_O=query.closest_O[i].copy(), normal_O=face_normals[face].copy(),
            distance_m=distance))
    return annotations


def finger_part_map(annotations: Sequence[ContactAnnotation]) -> dict[str, str]:
    """finger -> the part it touches most often (ties: the part of its deepest contact)."""
    by_finger: dict[str, list[ContactAnnotation]] = {}
    for annotation in annotations:
        by_finger.setdefault(annotation.finger, []).append(annotation)
    result = {}
    for finger, items in by_finger.items():
        counts = Counter(a.part for a in items)
        top = max(counts.values())
        tied = [a for a in items if counts[a.part] == top]
        result[finger] = min(tied, key=lambda a: (a.distance_m, a.part)).part
    return result


def contacts_on_part(annotations: Sequence[ContactAnnotation], part: str) -> bool:
    """True if there is at least one contact and every contact lies on `part`."""
    return len(annotations) > 0 and all(a.part == part for a in annotations)


def contacts_match(annotations: Sequence[ContactAnnotation], required: Mapping[str, str]) -> bool:
    """True if every required finger has at least one contact on its required part.

    Args:
        annotations: the grasp's contacts.
        required: finger -> part name.
    """
    touched = {(a.finger, a.part) for a in annotations}
    return all((finger, part) in touched for finger, part in required.items())
