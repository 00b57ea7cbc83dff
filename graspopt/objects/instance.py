"""Object instances: a watertight part-labelled mesh, its convex pieces and mass properties.

`ObjectInstance` is what every other module receives. `instance_from_pieces` builds one from
labelled convex point sets (the library's route); `instance_from_mesh` from an imported mesh plus
pieces (the import route). Everything is in the object frame O (z up, origin = bbox centre).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import manifold3d
import numpy as np
import trimesh
from scipy.spatial import ConvexHull

from graspopt.fileio import atomic_write


class ObjectError(ValueError):
    """A user-facing problem with an object request or a mesh file; the message says what to fix."""


def _frozen_array(values, dtype) -> np.ndarray:
    array = np.array(values, dtype=dtype, copy=True)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class ConvexPiece:
    """One convex solid (the convex hull of `vertices_O`), labelled by the part it belongs to.

    Attributes:
        vertices_O: (n, 3) hull vertices in O, metres.
        part: part name, one of the owning object's `part_names`.
    """

    vertices_O: np.ndarray
    part: str

    def __post_init__(self):
        object.__setattr__(self, "vertices_O", _frozen_array(self.vertices_O, np.float64))

    def hull_mesh(self) -> trimesh.Trimesh:
        """The piece as a closed, outward-oriented triangle mesh."""
        return trimesh.convex.convex_hull(self.vertices_O)

    def halfspaces(self) -> np.ndarray:
        """(m, 4) rows [n, d] with unit outward n: a point x is inside iff n . x + d <= 0 for all."""
        return ConvexHull(self.vertices_O).equations


@dataclass(frozen=True, eq=False)
class ObjectInstance:
    """A graspable rigid object in its frame O (z up, origin = centre of the axis-aligned bbox).

    Attributes:
        object_id: f"{category}-s{seed}-{paramhash8}" (library) or f"mesh-{contenthash8}" (import).
        category: library category, or "imported".
        seed: the library seed, None for imports.
        params: the sampled shape parameters (metres / radians), empty for imports.
        vertices_O: (V, 3) float64 mesh vertices in O, metres.
        faces: (F, 3) int64 triangles, outward (counter-clockwise) winding; the mesh is watertight.
        face_labels: (F,) int64 index into `part_names` for every face.
        part_names: the object's parts, e.g. ("body", "rim", "handle").
        convex_pieces: convex solids, each labelled by its part, whose union covers the mesh.
        density_kg_m3: uniform density (material, or bulk for a solid stand-in of a hollow object).
        mass_kg: mass.
        com_O: (3,) centre of mass in O, metres.
        inertia_O: (3, 3) rotational inertia about the COM, expressed in O, kg m^2.
        source: "library" or the imported file path(s).
    """

    object_id: str
    category: str
    seed: int | None
    params: dict[str, float]
    vertices_O: np.ndarray
    faces: np.ndarray
    face_labels: np.ndarray
    part_names: tuple[str, ...]
    convex_pieces: tuple[ConvexPiece, ...]
    density_kg_m3: float
    mass_kg: float
    com_O: np.ndarray
    inertia_O: np.ndarray
    source: str

    def __post_init__(self):
        object.__setattr__(self, "vertices_O", _frozen_array(self.vertices_O, np.float64))
        object.__setattr__(self, "faces", _frozen_array(self.faces, np.int64))
        object.__setattr__(self, "face_labels", _frozen_array(self.face_labels, np.int64))
        object.__setattr__(self, "com_O", _frozen_array(self.com_O, np.float64))
        object.__setattr__(self, "inertia_O", _frozen_array(self.inertia_O, np.float64))
        object.__setattr__(self, "part_names", tuple(self.part_names))
        object.__setattr__(self, "convex_pieces", tuple(self.convex_pieces))

    @property
    def extent_m(self) -> np.ndarray:
        """(3,) side lengths of the axis-aligned bounding box, metres."""
        return self.vertices_O.max(axis=0) - self.vertices_O.min(axis=0)

    @cached_property
    def mesh(self) -> trimesh.Trimesh:
        """The full mesh as a trimesh (built once, on first use; do not modify it)."""
        return trimesh.Trimesh(self.vertices_O.copy(), self.faces.copy(), process=False)

    def part_index(self, name: str) -> int:
        """Index of part `name` in `part_names`; ObjectError if the object has no such part."""
        if name not in self.part_names:
            raise ObjectError(f"object {self.object_id} has no part {name!r}; "
                              f"its parts are {list(self.part_names)}")
        return self.part_names.index(name)

    def part_mesh(self, name: str) -> trimesh.Trimesh:
        """The faces labelled `name` as an (open) surface mesh in O, for display and sampling."""
        face_mask = self.face_labels == self.part_index(name)
        return self.mesh.submesh([np.flatnonzero(face_mask)], append=True)

    def part_pieces(self, name: str) -> tuple[ConvexPiece, ...]:
        """The convex pieces labelled `name` (the closed, convex geometry of that part)."""
        self.part_index(name)
        return tuple(piece for piece in self.convex_pieces if piece.part == name)

    def with_mass(self, mass_kg: float) -> "ObjectInstance":
        """The same object with its density, mass and inertia scaled to weigh ``mass_kg`` (kg);
        shape, parts, convex pieces and centre of mass unchanged."""
        if not (np.isfinite(mass_kg) and mass_kg > 0):
            raise ObjectError(f"an object's mass must be a positive number of kg, got {mass_kg!r}")
        fraction = float(mass_kg) / float(self.mass_kg)
        return replace(self, density_kg_m3=self.density_kg_m3 * fraction, mass_kg=float(mass_kg),
                       inertia_O=self.inertia_O * fraction)


@dataclass(frozen=True, eq=False)
class SurfaceSamples:
    """Points sampled uniformly by area on an object's surface, in O.

    Attributes:
        points_O: (N, 3) metres.
        normals_O: (N, 3) outward unit normals (of the face each point lies on).
        labels: (N,) int64 index into `part_names`.
        part_names: the object's part names.
        face_index: (N,) int64 mesh face each point was drawn from.
    """

    points_O: np.ndarray
    normals_O: np.ndarray
    labels: np.ndarray
    part_names: tuple[str, ...]
    face_index: np.ndarray


def mass_properties(vertices_O: np.ndarray, faces: np.ndarray, density_kg_m3: float):
    """(mass_kg, com_O (3,), inertia about the COM in O (3, 3)) of a closed mesh."""
    mesh = trimesh.Trimesh(vertices_O, faces, process=False)
    properties = mesh.mass_properties
    volume = float(properties["volume"])
    if volume <= 0.0:
        raise ObjectError(f"mesh volume is {volume:.3g} m^3; faces may be inside out")
    # trimesh scales by its own density; rescale so the inertia matches density_kg_m3.
    ratio = density_kg_m3 / float(properties["density"])
    return (volume * density_kg_m3, np.asarray(properties["center_mass"]),
            np.asarray(properties["inertia"]) * ratio)


def hull_vertices(points: np.ndarray) -> np.ndarray:
    """The vertices of the convex hull of `points` (drops interior and duplicate points)."""
    return points[ConvexHull(points).vertices]


def union_labelled(manifolds: list[manifold3d.Manifold], labels: list[int]):
    """Union closed manifolds and label every output face by the input it came from.

    Args:
        manifolds: inputs, each made with `.as_original()` so that it has its own original id.
        labels: one label per input.

    Returns:
        (vertices (V, 3) float64, faces (F, 3) int64, face_labels (F,) int64).
    """
    label_of_id = {m.original_id(): label for m, label in zip(manifolds, labels)}
    union = manifold3d.Manifold.batch_boolean(manifolds, manifold3d.OpType.Add)
    if union.status() != manifold3d.Error.NoError:
        raise ObjectError(f"mesh union failed with manifold3d status {union.status()}")
    mesh = union.to_mesh64()
    vertices = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    faces = np.asarray(mesh.tri_verts, dtype=np.int64)
    face_labels = np.full(len(faces), -1, dtype=np.int64)
    run_index = np.asarray(mesh.run_index, dtype=np.int64) // 3  # triVert index -> triangle
    for run, original_id in enumerate(np.asarray(mesh.run_original_id)):
        face_labels[run_index[run]:run_index[run + 1]] = label_of_id[int(original_id)]
    if (face_labels < 0).any():
        raise ObjectError("internal: some union faces could not be traced to an input part")
    return vertices, faces, face_labels


def instance_from_pieces(*, object_id: str, category: str, seed: int | None, params: dict,
                         part_names: tuple[str, ...], pieces: list[tuple[str, np.ndarray]],
                         density_kg_m3: float, source: str) -> ObjectInstance:
    """Build an instance whose solid is exactly the union of labelled convex point sets.

    The mesh is recentred so that O is the centre of its bounding box; pieces move with it.
    """
    manifolds, labels = [], []
    for part, points in pieces:
        hull = manifold3d.Manifold.hull_points(np.asarray(points, dtype=np.float64)).as_original()
        if hull.is_empty() or hull.volume() <= 0.0:
            raise ObjectError(f"internal: degenerate convex piece for part {part!r} of {object_id}")
        manifolds.append(hull)
        labels.append(part_names.index(part))
    vertices, faces, face_labels = union_labelled(manifolds, labels)
    center = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    vertices = vertices - center
    convex_pieces = tuple(ConvexPiece(hull_vertices(np.asarray(points, float) - center), part)
                          for part, points in pieces)
    return instance_from_mesh(object_id=object_id, category=category, seed=seed, params=params,
                              vertices_O=vertices, faces=faces, face_labels=face_labels,
                              part_names=part_names, convex_pieces=convex_pieces,
                              density_kg_m3=density_kg_m3, source=source)


def instance_from_mesh(*, object_id, category, seed, params, vertices_O, faces, face_labels,
                       part_names, convex_pieces, density_kg_m3, source) -> ObjectInstance:
    """Check a finished mesh (watertight, labelled) and attach mass properties."""
    mesh = trimesh.Trimesh(vertices_O, faces, process=False)
    if not (mesh.is_watertight and mesh.is_volume):
        raise ObjectError(f"internal: mesh of {object_id} is not a watertight volume")
    mass_kg, com_O, inertia_O = mass_properties(vertices_O, faces, density_kg_m3)
    return ObjectInstance(
        object_id=object_id, category=category, seed=seed, params=dict(params),
        vertices_O=vertices_O, faces=faces, face_labels=face_labels, part_names=tuple(part_names),
        convex_pieces=tuple(convex_pieces), density_kg_m3=float(density_kg_m3),
        mass_kg=float(mass_kg), com_O=com_O, inertia_O=inertia_O, source=source)


def sample_surface(obj: ObjectInstance, num_points: int = 8192, seed: int = 0) -> SurfaceSamples:
    """Sample `num_points` points uniformly by area on the surface, with normals and part labels."""
    if num_points <= 0:
        raise ObjectError(f"num_points must be positive, got {num_points}")
    points, face_index = trimesh.sample.sample_surface(obj.mesh, num_points, seed=seed)
    face_index = np.asarray(face_index, dtype=np.int64)
    return SurfaceSamples(points_O=np.asarray(points, dtype=np.float64),
                          normals_O=np.asarray(obj.mesh.face_normals[face_index], dtype=np.float64),
                          labels=obj.face_labels[face_index].copy(), part_names=obj.part_names,
                          face_index=face_index)


def write_atomic(path: Path, data: bytes | str) -> Path:
    """Write a file atomically (see `graspopt.fileio.atomic_write`)."""
    return atomic_write(path, data)


def _obj_text(vertices: np.ndarray, faces: np.ndarray, header: str) -> str:
    lines = [f"# {header}"]
    lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    return "\n".join(lines) + "\n"


def export_object(obj: ObjectInstance, out_dir) -> dict[str, Path]:
    """Write an object for other tools (Drake, viewers, datasets); every file written atomically.
    Piece files an earlier export left in the folder are removed.

    Files: mesh.obj (O frame, metres), face_labels.json ({"part_names", "face_labels"}),
    pieces/piece_NNN.obj (one closed convex hull per piece, usable as a Drake `Convex`),
    pieces.json ([{"file", "part"}]), meta.json (id, category, seed, params, mass, COM, inertia).

    Returns:
        {"mesh", "face_labels", "pieces", "meta"} -> path, plus "piece_NNN" -> path per piece.
    """
    out = Path(out_dir)
    written = {"mesh": write_atomic(out / "mesh.obj", _obj_text(
        obj.vertices_O, obj.faces, f"{obj.object_id} in frame O (z up, bbox centre), metres"))}
    written["face_labels"] = write_atomic(out / "face_labels.json", json.dumps(
        {"part_names": list(obj.part_names), "face_labels": obj.face_labels.tolist()}))
    piece_entries = []
    for index, piece in enumerate(obj.convex_pieces):
        hull = piece.hull_mesh()
        name = f"piece_{index:03d}"
        written[name] = write_atomic(out / "pieces" / f"{name}.obj", _obj_text(
            hull.vertices, hull.faces, f"{obj.object_id} convex piece {index} ({piece.part})"))
        piece_entries.append({"file": f"pieces/{name}.obj", "part": piece.part})
    written["pieces"] = write_atomic(out / "pieces.json", json.dumps(piece_entries, indent=1))
    for stale in sorted((out / "pieces").glob("piece_*.obj")):  # left by an earlier export into this folder
        if stale.stem not in written:
            stale.unlink()
    meta = {
        "object_id": obj.object_id, "category": obj.category, "seed": obj.seed,
        "params": obj.params, "part_names": list(obj.part_names), "source": obj.source,
        "frame": "O: z up, origin at the centre of the axis-aligned bounding box, metres",
        "extent_m": obj.extent_m.tolist(), "density_kg_m3": obj.density_kg_m3,
        "mass_kg": obj.mass_kg, "com_O": obj.com_O.tolist(), "inertia_O": obj.inertia_O.tolist(),
        "num_faces": int(len(obj.faces)), "num_convex_pieces": len(obj.convex_pieces),
    }
    written["meta"] = write_atomic(out / "meta.json", json.dumps(meta, indent=1))
    return written
