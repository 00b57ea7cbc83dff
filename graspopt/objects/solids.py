"""Turning an imported triangle soup into one solid: union of closed shells, and the gap check.

A mesh may hold several closed shells that overlap or touch (two boxes modelled through each
other, a handle pushed into a body): their faces inside the other shell are not surface and the
summed volume is wrong, and shells sharing an edge make it non-manifold. `union_shells` unions
them with manifold3d, keeping each face's part label. A mesh whose solids stay apart after that
(a gap between parts) would be simulated as one rigid body held together by nothing;
`check_connected` refuses it, naming the gap, unless disconnected solids are allowed.
"""

from __future__ import annotations

import itertools

import manifold3d
import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from graspopt.objects.instance import ObjectError

# Solids closer than this (metres) touch: they are one rigid body as far as grasping goes. A gap
# this thin is a modelling seam between primitives modelled as touching (at 0.01 mm, 49 of
# pybullet's 1,000 random_urdfs meshes were refused as separate solids, at 0.1 mm 19, whose
# gaps are 0.14-59 mm), below the grasp program's 0.3 mm penetration tolerance.
GAP_TOLERANCE_M = 1e-4


def edge_counts(faces: np.ndarray) -> tuple[int, int]:
    """(open boundary edges: one face, non-manifold edges: more than two faces) of a mesh."""
    _, counts = np.unique(np.sort(np.asarray(faces)[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1),
                          axis=0, return_counts=True)
    return int((counts == 1).sum()), int((counts > 2).sum())


def _without_coincident_faces(faces: np.ndarray) -> np.ndarray:
    """Indices of faces to keep: two faces on the same three vertices with opposite winding are
    the wall between two touching shells (both dropped); a repeated face is kept once.

    Per vertex set, the faces wound as its first face (in face order) and those wound the other
    way pair off in face order; of the unpaired ones, the first is kept. Vectorised: faces are
    grouped by vertex set in one sort, with no loop over groups.
    """
    faces = np.asarray(faces)
    count = len(faces)
    if count == 0:
        return np.zeros(0, np.int64)
    _, inverse, counts = np.unique(np.sort(faces, axis=1), axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    first = np.argsort(inverse, kind="stable")[np.concatenate([[0], np.cumsum(counts)[:-1]])]
    reference = faces[first][inverse]  # (F, 3): the first face of each face's group
    start = np.argmax(faces == reference[:, :1], axis=1)  # where the reference's first vertex sits
    forward = faces[np.arange(count), (start + 1) % 3] == reference[:, 1]  # same cyclic order
    num_forward = np.bincount(inverse, weights=forward, minlength=len(counts)).astype(np.int64)
    pairs = np.minimum(num_forward, counts - num_forward)  # walls per group
    winding_class = 2 * inverse + ~forward  # (group, winding)
    order = np.argsort(winding_class, kind="stable")
    class_start = np.concatenate([[0], np.cumsum(np.bincount(winding_class, minlength=2 * len(counts)))[:-1]])
    rank = np.empty(count, np.int64)  # position of a face among its group's faces of its winding
    rank[order] = np.arange(count) - class_start[winding_class[order]]
    return np.flatnonzero(rank == pairs[inverse])  # the first unpaired face of its group


def shells(vertices: np.ndarray, faces: np.ndarray) -> list[np.ndarray]:
    """Face index groups of the closed shells of a (vertex-merged) mesh, sorted by first face.

    Faces are joined across every edge they share with exactly one other face. At an edge
    shared by more faces (shells touching or overlapping there), each face that opens a solid
    wedge around the edge is joined to the face that closes it (`_wedge_pairs`), so touching
    shells come apart as the solids they bound.
    """
    faces = np.asarray(faces, np.int64)
    count = len(faces)
    start, end = faces.reshape(-1), faces[:, [1, 2, 0]].reshape(-1)
    owner = np.repeat(np.arange(count), 3)
    keys = np.stack([np.minimum(start, end), np.maximum(start, end)], axis=1)
    _, inverse, sizes = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(inverse, kind="stable")
    bounds = np.concatenate([[0], np.cumsum(sizes)])
    two = bounds[:-1][sizes == 2]  # manifold edges, the common case
    pairs = list(zip(owner[order[two]], owner[order[two + 1]]))
    for group in np.flatnonzero(sizes > 2):
        members = order[bounds[group]:bounds[group + 1]]
        pairs += _wedge_pairs(vertices, faces, owner[members], start[members[0]], end[members[0]])
    if not pairs:
        return [np.array([f]) for f in range(count)]
    rows, cols = np.asarray(pairs, np.int64).T
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(count, count))
    _, component = connected_components(graph, directed=False)
    groups = [np.flatnonzero(component == c) for c in np.unique(component)]
    return sorted(groups, key=lambda g: int(g[0]))


def _wedge_pairs(vertices, faces, members, u: int, v: int) -> list[tuple[int, int]]:
    """Pair the faces around the edge (u, v) so that each pair bounds one solid wedge.

    With axis a = u -> v and a face's direction d (from the edge to its third vertex) at angle
    theta about a: a face running u -> v has its outward normal (a x d) toward larger theta, so
    its solid lies just below it; a face running v -> u opens a solid toward larger theta, closed
    by the next face in angle. Ties (coincident faces) put the closing face first.
    """
    p_u, p_v = vertices[u], vertices[v]
    axis = (p_v - p_u) / np.linalg.norm(p_v - p_u)
    entries = []
    for face_index in members:
        face = faces[face_index]
        k = int(np.flatnonzero(face == u)[0])
        forward = face[(k + 1) % 3] == v  # the face runs u -> v
        w = next(int(x) for x in face if x != u and x != v)
        d = vertices[w] - p_u
        d = d - np.dot(d, axis) * axis
        reference = d if not entries else entries[0][3]
        angle = np.arctan2(np.dot(np.cross(reference, d), axis), np.dot(reference, d))
        entries.append((round(float(angle) % (2 * np.pi), 9), 0 if forward else 1, int(face_index), d))
    entries.sort(key=lambda e: (e[0], e[1]))
    pairs = []
    for i, (_, kind, face_index, _) in enumerate(entries):
        if kind == 1:  # opens a wedge: closed by the next face in angle
            nxt = entries[(i + 1) % len(entries)]
            if nxt[1] == 0:
                pairs.append((face_index, nxt[2]))
    return pairs


def _manifold(vertices: np.ndarray, faces: np.ndarray, face_ids: np.ndarray) -> manifold3d.Manifold:
    used, compact = np.unique(faces, return_inverse=True)
    return manifold3d.Manifold(manifold3d.Mesh64(
        vert_properties=np.ascontiguousarray(vertices[used], dtype=np.float64),
        tri_verts=np.ascontiguousarray(compact.reshape(-1, 3), dtype=np.uint64),
        face_id=np.ascontiguousarray(face_ids, dtype=np.uint64)))


def union_shells(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray, what: str):
    """One solid from a mesh made of closed shells (overlapping, touching, or sharing edges).

    Args:
        vertices: (V, 3) merged vertices; faces: (F, 3); labels: (F,) part label per face.
        what: how to name the mesh in messages.

    Returns:
        (vertices, faces, labels) of the manifold3d union; every output face carries the label
        of the input face it lies on. ``None`` if the mesh is one shell that is already a volume
        or holds an inward-facing shell (a cavity: the shells are one solid as they are).

    Raises:
        ObjectError: a shell is not closed on its own, saying exactly what is wrong.
    """
    kept = _without_coincident_faces(faces)
    groups = shells(vertices, faces[kept])
    if len(groups) < 2 and len(kept) == len(faces):
        return None
    solids = []
    for index, group in enumerate(groups):
        members = kept[group]
        shell = trimesh.Trimesh(vertices, faces[members], process=False)
        shell.remove_unreferenced_vertices()
        open_edges, nonmanifold = edge_counts(shell.faces)
        if open_edges or nonmanifold or not shell.is_winding_consistent:
            raise ObjectError(
                f"{what}: closed shells touch or overlap there ({edge_counts(faces)[1]} non-manifold edges, no "
                f"holes), but shell {index + 1} of {len(groups)} is not closed on its own ({open_edges} open, "
                f"{nonmanifold} non-manifold edges); --repair only fills holes and cannot fix this: export each "
                f"closed shell as its own file (--part-file NAME=PATH) or union them in a mesh tool (Blender: "
                f"Boolean modifier, Union)")
        if shell.volume < 0:
            return None  # an inward-facing shell: a cavity of another one
        solids.append(_manifold(vertices, faces[members], members))
    union = manifold3d.Manifold.batch_boolean(solids, manifold3d.OpType.Add)
    if union.status() != manifold3d.Error.NoError or union.is_empty():
        raise ObjectError(f"{what}: the union of its {len(groups)} closed shells failed (manifold3d "
                          f"{union.status()}); union them in a mesh tool (Blender: Boolean modifier, Union)")
    mesh = union.to_mesh64()
    out_faces = np.asarray(mesh.tri_verts, dtype=np.int64)
    out_labels = np.asarray(labels)[np.asarray(mesh.face_id, dtype=np.int64)]
    return np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3], out_faces, out_labels


def check_connected(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray, part_names, what: str,
                    allow_disconnected: bool) -> list[float]:
    """Refuse a mesh of solids that do not touch (a gap between them), naming the gap.

    Returns:
        The gaps (metres) between groups of touching solids, empty for one connected solid.

    Raises:
        ObjectError: there is a gap wider than `GAP_TOLERANCE_M` and not ``allow_disconnected``.
    """
    groups = shells(vertices, faces)
    if len(groups) < 2:
        return []
    solids = [_manifold(vertices, faces[g], g) for g in groups]
    search_m = float(np.ptp(vertices, axis=0).max())
    parent = list(range(len(groups)))

    def root(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    gaps = {}
    for i, j in itertools.combinations(range(len(groups)), 2):
        gap = solids[i].min_gap(solids[j], search_m)
        gaps[i, j] = gap
        if gap <= GAP_TOLERANCE_M:
            parent[root(i)] = root(j)
    clusters = sorted({root(i) for i in range(len(groups))})
    if len(clusters) < 2:
        return []
    between = sorted(gap for (i, j), gap in gaps.items() if root(i) != root(j))
    if not allow_disconnected:
        i, j = min(((i, j) for (i, j), g in gaps.items() if root(i) != root(j)), key=lambda pair: gaps[pair])
        parts_of = [", ".join(sorted({str(part_names[k]) for k in np.unique(labels[groups[n]])})) for n in (i, j)]
        which = (f"two of its solids (part {parts_of[0]})" if parts_of[0] == parts_of[1] else
                 f"parts {parts_of[0]} and {parts_of[1]}")
        raise ObjectError(
            f"{what} is {len(clusters)} separate solids: {which} are {between[0] * 1000:.2f} mm apart at the "
            f"closest; they would be "
            f"simulated as one rigid body held together by nothing; close the gap in the mesh, or pass "
            f"--allow-disconnected (allow_disconnected=True) to import it anyway")
    return between
