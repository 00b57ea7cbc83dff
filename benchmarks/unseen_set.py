"""Our own unseen benchmark set: ten part-labelled meshes made by a process other than the library's.

Five are library meshes changed the way real meshes differ from their templates (seeded
non-uniform scaling, loop subdivision, vertex noise along the normals, bending), their per-face
part labels carried over face by face; five are CSG compositions made with manifold3d, each part a
separate solid file (a body plus a handle, a thin 8 mm plate with a knob, a dumbbell of three
solids, a T-handle, a rounded block of about 1.5 kg). Everything is drawn from one seed.

Each mesh is written as a user would hand it over (an OBJ plus a face-label JSON, or one OBJ per
part) and imported with the command a user runs, ``python -m graspopt.objects --import ... --out DIR``;
the benchmark then synthesizes on DIR, so the program sees no category, parameters or shape hints.
Units: metres, kg/m^3; frame O of each source mesh is arbitrary (the import recentres it).
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's packages, not an installed copy

import graspopt  # noqa: F401,E402  (Drake's parser before coacd)
import manifold3d

from graspopt.objects import make_object
from graspopt.objects.cli import main as objects_main

SEED = 0
STEEL_KG_M3 = 7800.0


@dataclass(frozen=True)
class SourceMesh:
    """One unseen object as a user would hand it over: parts as files, or one file plus labels.

    Attributes:
        name: file stem of the object (also its output folder).
        parts: part name -> (vertices (V, 3) m, faces (F, 3)), each a closed solid (CSG objects);
            or one entry "mesh" when ``face_labels`` is given.
        face_labels: part name per face of the single mesh (library-derived objects), else None.
        density_kg_m3: the density the import is given (``--density``).
        how: one line on how it was made (for the benchmark's log).
    """

    name: str
    parts: dict[str, tuple[np.ndarray, np.ndarray]]
    face_labels: tuple[str, ...] | None
    density_kg_m3: float
    how: str


# --- library meshes, changed ------------------------------------------------------------------

def _library(category: str, seed: int):
    obj = make_object(category, seed)
    labels = tuple(obj.part_names[i] for i in obj.face_labels)
    return np.array(obj.vertices_O), np.array(obj.faces), labels, obj.density_kg_m3


def _subdivide(vertices, faces, labels):
    """One 1-to-4 split of every face; each new face keeps its parent's label."""
    new_vertices, new_faces, index = trimesh.remesh.subdivide(vertices, faces, return_index=True)
    new_labels = [None] * len(new_faces)
    for parent, children in index.items():
        for child in np.atleast_1d(children):
            new_labels[int(child)] = labels[int(parent)]
    return new_vertices, new_faces, tuple(new_labels)


def _normal_noise(vertices, faces, sigma_m: float, rng) -> np.ndarray:
    """Move every vertex along its (area-weighted) normal by N(0, sigma) metres."""
    normals = trimesh.Trimesh(vertices, faces, process=False).vertex_normals
    return vertices + normals * rng.normal(0.0, sigma_m, size=(len(vertices), 1))


def _bend(vertices, sagitta_m: float) -> np.ndarray:
    """Bend along the longest axis: the thinnest axis is displaced by ``sagitta_m`` times
    (2 s / L)^2, s the signed distance from the middle of the long axis (an arc's sagitta)."""
    extent = vertices.max(axis=0) - vertices.min(axis=0)
    long_axis, thin_axis = int(np.argmax(extent)), int(np.argmin(extent))
    middle = 0.5 * (vertices[:, long_axis].max() + vertices[:, long_axis].min())
    s = (vertices[:, long_axis] - middle) / (0.5 * extent[long_axis])
    bent = vertices.copy()
    bent[:, thin_axis] += sagitta_m * s**2
    return bent


def library_derived(rng) -> list[SourceMesh]:
    """Five library meshes, scaled, remeshed, noised or bent, with their per-face labels."""
    out = []
    v, f, labels, density = _library("mug", 3)
    scale = rng.uniform(0.75, 1.35, size=3)
    out.append(SourceMesh("mug_stretched", {"mesh": (v * scale, f)}, labels, density,
                          f"library mug (seed 3) scaled by {np.round(scale, 2).tolist()}"))
    v, f, labels, density = _library("bottle", 5)
    v, f, labels = _subdivide(v, f, labels)
    out.append(SourceMesh("bottle_remeshed", {"mesh": (_normal_noise(v, f, 3e-4, rng), f)}, labels, density,
                          "library bottle (seed 5), subdivided once, 0.3 mm normal noise"))
    v, f, labels, density = _library("spatula", 2)
    sagitta = rng.uniform(0.015, 0.03)
    out.append(SourceMesh("spatula_bent", {"mesh": (_bend(v, sagitta), f)}, labels, density,
                          f"library spatula (seed 2) bent by a {sagitta * 100:.1f} cm sagitta"))
    v, f, labels, density = _library("hammer", 4)
    scale = rng.uniform(0.8, 1.25, size=3)
    out.append(SourceMesh("hammer_scaled", {"mesh": (_normal_noise(v * scale, f, 2e-4, rng), f)}, labels, density,
                          f"library hammer (seed 4) scaled by {np.round(scale, 2).tolist()}, 0.2 mm noise"))
    v, f, labels, density = _library("teapot", 1)
    scale = rng.uniform(0.85, 1.2, size=3)
    out.append(SourceMesh("teapot_scaled", {"mesh": (_normal_noise(v * scale, f, 2e-4, rng), f)}, labels, density,
                          f"library teapot (seed 1) scaled by {np.round(scale, 2).tolist()}, 0.2 mm noise"))
    return out


# --- CSG compositions -------------------------------------------------------------------------

def _arrays(solid: manifold3d.Manifold) -> tuple[np.ndarray, np.ndarray]:
    mesh = solid.to_mesh64()
    return np.asarray(mesh.vert_properties, float)[:, :3], np.asarray(mesh.tri_verts, np.int64)


def _cylinder_x(length: float, radius: float) -> manifold3d.Manifold:
    """A cylinder along x, centred at the origin."""
    return manifold3d.Manifold.cylinder(length, radius, -1.0, 48, True).rotate([0.0, 90.0, 0.0])


def csg_compositions(rng) -> list[SourceMesh]:
    """Five manifold3d compositions, one closed solid per part."""
    M = manifold3d.Manifold
    out = []
    # A cup: a 4 mm walled cylinder with a bottom, and a half-ring handle overlapping its wall.
    radius, height, wall = rng.uniform(0.035, 0.045), rng.uniform(0.09, 0.11), 0.004
    body = M.cylinder(height, radius, -1.0, 64) - M.cylinder(height, radius - wall, -1.0, 64).translate([0, 0, wall])
    ring = manifold3d.CrossSection.circle(0.006, 16).translate([0.03, 0.0])
    half_ring = M.revolve(ring, 32, 180.0)  # in the xy plane, y >= 0, ends at x = -+3 cm
    x_to_z_y_to_x = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    v, f = _arrays(half_ring)
    handle = (v @ x_to_z_y_to_x.T + [radius - 0.002, 0.0, height / 2], f)  # ends on the wall, bulging out
    out.append(SourceMesh("cup_with_handle", {"body": _arrays(body), "handle": handle}, None, 900.0,
                          f"CSG cup r {radius * 100:.1f} cm, h {height * 100:.1f} cm, 4 mm wall, ring handle"))
    # A plate 8 mm thick with a knob on it.
    size = rng.uniform([0.14, 0.09], [0.18, 0.12])
    plate = M.cube([size[0], size[1], 0.008], True)
    knob = M.cylinder(0.03, 0.012, -1.0, 48).translate([0, 0, 0.002])
    out.append(SourceMesh("plate_with_knob", {"plate": _arrays(plate), "knob": _arrays(knob)}, None, 1200.0,
                          f"CSG plate {size[0] * 100:.1f} x {size[1] * 100:.1f} x 0.8 cm with a 2.4 cm knob"))
    # A steel dumbbell of three solids: a bar through two discs.
    bar_length, disc_radius = rng.uniform(0.18, 0.22), rng.uniform(0.04, 0.045)
    bar = _cylinder_x(bar_length, 0.010)
    disc = _cylinder_x(0.012, disc_radius)
    offset = bar_length / 2 - 0.03
    out.append(SourceMesh("dumbbell", {"bar": _arrays(bar), "weight_a": _arrays(disc.translate([-offset, 0, 0])),
                                       "weight_b": _arrays(disc.translate([offset, 0, 0]))}, None, STEEL_KG_M3,
                          f"CSG steel dumbbell: bar {bar_length * 100:.1f} x 2.0 cm, 1.2 cm discs r {disc_radius * 100:.1f} cm"))
    # A T-handle: a 1 cm shaft into a crossbar.
    shaft_length = rng.uniform(0.13, 0.17)
    shaft = M.cylinder(shaft_length, 0.005, -1.0, 32).translate([0, 0, -shaft_length])
    crossbar = _cylinder_x(0.10, 0.014).translate([0, 0, 0.01])
    out.append(SourceMesh("t_handle", {"shaft": _arrays(shaft), "crossbar": _arrays(crossbar)}, None, 1100.0,
                          f"CSG T-handle: shaft {shaft_length * 100:.1f} cm x 1.0 cm, crossbar 10 x 2.8 cm"))
    # A rounded block (cube intersected with a sphere) of about 1.5 kg.
    side = rng.uniform(0.095, 0.105)
    block = M.cube([side] * 3, True) ^ M.sphere(0.68 * side, 64)
    density = 1.5 / block.volume()
    out.append(SourceMesh("heavy_block", {"body": _arrays(block)}, None, float(density),
                          f"CSG rounded block {side * 100:.1f} cm, density {density:.0f} kg/m^3 (1.5 kg)"))
    return out


def build_sources(seed: int = SEED) -> list[SourceMesh]:
    """The ten source meshes, the same for the same seed."""
    rng = np.random.default_rng(seed)
    return library_derived(rng) + csg_compositions(rng)


def _write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(trimesh.exchange.obj.export_obj(trimesh.Trimesh(vertices, faces, process=False),
                                                    include_normals=False, include_texture=False))
    return path


def import_source(source: SourceMesh, out: Path) -> Path:
    """Write ``source`` as files and import it with ``python -m graspopt.objects --import``; the
    exported folder (the reference synthesis takes). An import error raises ``RuntimeError``."""
    folder = out / "objects" / source.name
    if (folder / "meta.json").is_file():
        return folder.resolve()
    files = out / "sources" / source.name
    argv = ["--density", repr(source.density_kg_m3), "--out", str(folder)]
    if source.face_labels is not None:
        vertices, faces = source.parts["mesh"]
        mesh = _write_obj(files / "mesh.obj", vertices, faces)
        names = list(dict.fromkeys(source.face_labels))
        (files / "labels.json").write_text(json.dumps(
            {"part_names": names, "face_labels": [names.index(label) for label in source.face_labels]}))
        argv = ["--import", str(mesh), "--face-labels", str(files / "labels.json"), *argv]
    else:
        argv = ["--import", *argv]
        for part, (vertices, faces) in source.parts.items():
            argv += ["--part-file", f"{part}={_write_obj(files / f'{part}.obj', vertices, faces)}"]
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
        code = objects_main(argv)
    if code != 0:
        raise RuntimeError(f"importing {source.name} failed: {stderr.getvalue().strip()}")
    return folder.resolve()


def unseen_objects(out: Path, seed: int = SEED) -> list[tuple[str, str]]:
    """(name, exported folder) of every object of the set, built and imported under ``out``."""
    return [(source.name, str(import_source(source, out))) for source in build_sources(seed)]


if __name__ == "__main__":
    import sys

    from graspopt.objects import load_object

    target = Path(sys.argv[1] if len(sys.argv) > 1 else "/tmp/unseen_set")
    for source in build_sources():
        obj = load_object(import_source(source, target))
        print(f"{source.name}: {source.how}; parts {list(obj.part_names)}, {len(obj.faces)} faces, "
              f"{len(obj.convex_pieces)} pieces, extent {np.round(obj.extent_m * 100, 1).tolist()} cm, "
              f"{obj.mass_kg:.3f} kg")
