"""Import user meshes (OBJ/STL/PLY/GLB) as part-labelled objects, with cached COACD pieces.

Parts come from one file per part, a per-face label array, or nothing (one part "body"). Each
part is decomposed into convex pieces by COACD; results are cached on disk by content hash so a
second load skips the decomposition. `load_object` is the single entry point for any reference.
"""

from __future__ import annotations

import faulthandler
import hashlib
import io
import json
import logging
import os
import pickle
import tempfile
import time
from pathlib import Path

import coacd
import manifold3d
import numpy as np
import trimesh
from scipy.spatial import cKDTree
from tqdm import tqdm

from graspopt.objects.instance import (
    ConvexPiece, ObjectError, ObjectInstance, hull_vertices, instance_from_mesh, union_labelled,
    write_atomic)
from graspopt.objects.library import (
    LIBRARY_ID_PATTERN, list_categories, make_object, object_from_id)
from graspopt.objects.solids import check_connected, edge_counts, union_shells

log = logging.getLogger(__name__)

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off")
EXTENT_LIMITS_M = (0.01, 1.0)
UNIT_SCALES = (("millimetres", 0.001), ("centimetres", 0.01), ("inches", 0.0254))  # to metres, for the units hint
CACHE_FORMAT = 1
DEFAULT_PART = "body"


def cache_root() -> Path:
    """$GRASPOPT_CACHE if that variable is set, else ~/.cache/graspopt: where caches live."""
    root = os.environ.get("GRASPOPT_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "graspopt"


def default_cache_dir() -> Path:
    """The COACD cache: `cache_root()` / coacd."""
    return cache_root() / "coacd"


def _read_mesh(path) -> tuple[np.ndarray, np.ndarray]:
    """Read a mesh file as raw (vertices (V, 3) float64, faces (F, 3) int64); no cleanup yet."""
    path = Path(path)
    if path.is_dir():
        raise ObjectError(f"{str(path)!r} is a folder, not a mesh file: import a mesh file (.obj/.stl/.ply/.glb), "
                          "or pass an exported object folder as --object to synthesize or generate")
    if not path.is_file():
        raise ObjectError(f"mesh file {str(path)!r} does not exist")
    if path.suffix.lower() in (".npy", ".xyz", ".txt", ".pcd"):
        raise ObjectError(f"{str(path)!r} is a point cloud, not a mesh: whatever needs the object's surface "
                          "(import, verification, refinement, views) needs a mesh file (.obj/.stl/.ply/.glb)")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as error:  # trimesh raises many types for malformed files
        raise ObjectError(f"could not read mesh file {str(path)!r}: {error}") from None
    vertices = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=np.float64)
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64)
    if len(faces) == 0 or len(vertices) == 0:
        raise ObjectError(f"mesh file {str(path)!r} contains no triangles")
    if not np.isfinite(vertices).all():
        bad = int((~np.isfinite(vertices)).any(axis=1).sum())
        raise ObjectError(f"mesh file {str(path)!r} has {bad} vertices with NaN or infinite "
                          f"coordinates; fix or remove them in the file")
    return vertices, faces


def _edge_report(mesh: trimesh.Trimesh) -> str:
    """What keeps a mesh from being closed, in words (edge counts of `solids.edge_counts`)."""
    open_edges, nonmanifold = edge_counts(mesh.faces)
    return (f"{open_edges} open boundary edges, {nonmanifold} non-manifold edges (shared by > 2 faces), "
            f"winding consistent: {mesh.is_winding_consistent}")


def _closed_mesh(vertices, faces, labels, what: str, repair: bool):
    """Merge duplicate vertices, drop faces left with a repeated vertex, and require a watertight
    volume; optionally fill holes and flip inside-out faces first.

    A mesh without holes made of several closed shells (overlapping, touching, or sharing edges,
    which makes those edges non-manifold) is replaced by their manifold3d union
    (`graspopt.objects.solids.union_shells`).

    Returns:
        (vertices, faces, labels) of the cleaned mesh; labels follow faces added by repair or
        split by the union.
    """
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    corners = np.asarray(mesh.faces)
    proper = (corners[:, 0] != corners[:, 1]) & (corners[:, 1] != corners[:, 2]) & (corners[:, 0] != corners[:, 2])
    if not proper.all():  # a face on fewer than three distinct vertices has no area and no place in a volume
        log.info("%s: dropped %d faces with a repeated vertex", what, int((~proper).sum()))
        mesh.update_faces(proper)
        labels = np.asarray(labels)[proper]
    open_edges, nonmanifold = edge_counts(mesh.faces)
    if open_edges == 0:
        united = union_shells(np.asarray(mesh.vertices), np.asarray(mesh.faces, np.int64), labels, what)
        if united is not None:
            log.info("%s: unioned its closed shells with manifold3d", what)
            mesh, labels = trimesh.Trimesh(united[0], united[1], process=False), united[2]
    if not (mesh.is_watertight and mesh.is_volume) and repair:
        old_centroids, old_count = mesh.triangles_center.copy(), len(mesh.faces)
        trimesh.repair.fill_holes(mesh)
        trimesh.repair.fix_winding(mesh)
        trimesh.repair.fix_inversion(mesh)
        if len(mesh.faces) > old_count:  # new faces take the label of the nearest old face
            _, nearest = cKDTree(old_centroids).query(mesh.triangles_center[old_count:])
            labels = np.concatenate([labels, labels[nearest]])
    if not (mesh.is_watertight and mesh.is_volume):
        raise ObjectError(f"{what} is not a closed (watertight) volume: {_edge_report(mesh)}; "
                          f"{_closing_hint(mesh, open_edges, nonmanifold, repair)}")
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, np.int64), labels


def import_first_hint(path, how_read: str) -> str:
    """The note a command that reads a mesh file as it is adds to an import error: ``how_read``
    (e.g. "synthesize reads a mesh file in metres, as it is"), then how to import, scale or repair
    the file first with `python -m graspopt.objects` and pass the folder instead."""
    return (f"({how_read}; to scale or repair it, import it first: python -m graspopt.objects --import {path} "
            "[--scale S] [--repair] --out DIR, then --object DIR)")


def _closing_hint(mesh, open_edges: int, nonmanifold: int, repair: bool) -> str:
    """What to do about a mesh that is still not a volume, by what is wrong with it."""
    if open_edges and repair:
        return "hole filling did not close it; repair the mesh in a tool such as MeshLab or Blender (3D Print toolbox)"
    if open_edges:
        return ("repair it (MeshLab, Blender 3D Print toolbox) or pass repair=True / --repair to try automatic "
                "hole filling")
    if mesh.is_watertight and mesh.is_winding_consistent and mesh.volume < 0:
        return ("it is closed but inside out (its faces wind so that the normals point inward); " + (
            "--repair could not flip it" if repair else "pass --repair to flip it") +
            ", or flip the normals in a mesh tool (Blender: Mesh > Normals > Flip)")
    if not mesh.is_winding_consistent:
        return ("it has no holes but its faces are not consistently oriented; " + (
            "--repair could not orient them" if repair else "pass --repair to orient them") +
            ", or recalculate the normals outside in a mesh tool (Blender: Mesh > Normals)")
    return ("it has no holes, so --repair (hole filling) cannot help; " + (
        f"{nonmanifold} edges are shared by more than two faces: " if nonmanifold else "") +
        "split it into closed shells or union them in a mesh tool (Blender: Boolean modifier, Union)")


def _resolve_scale(extent_m: float, scale: float | None, what: str) -> float:
    lo, hi = EXTENT_LIMITS_M
    if scale is None:
        if not lo <= extent_m <= hi:
            fits = [f"in {unit} pass --scale {factor:g} (scale={factor:g})" for unit, factor in UNIT_SCALES
                    if lo <= extent_m * factor <= hi]
            unit_hint = ("if the file is " + ", if ".join(fits) if fits
                         else "pass --scale S (scale=S) to convert it to metres")
            raise ObjectError(f"{what}: mesh extent {extent_m:.4g} (units?) is outside "
                              f"{lo}-{hi} m; {unit_hint}")
        return 1.0
    if not (np.isfinite(scale) and scale > 0):
        raise ObjectError(f"scale must be a positive number, got {scale!r}")
    if not lo <= extent_m * scale <= hi:
        raise ObjectError(f"{what}: after --scale {scale:g} the extent is {extent_m * scale:.4g} m, "
                          f"outside {lo}-{hi} m (a fixed limit: the sizes of objects these hands can grasp); "
                          "check the --scale value")
    return float(scale)


def _parse_face_labels(face_labels, part_names, face_count: int, what: str):
    """Per-face labels from a list/array or a .npy/.json file -> (labels (F,) int64, names)."""
    if isinstance(face_labels, (str, Path)):
        label_path = Path(face_labels)
        if not label_path.is_file():
            raise ObjectError(f"face label file {str(label_path)!r} does not exist")
        try:
            if label_path.suffix == ".npy":
                face_labels = np.load(label_path, allow_pickle=False)
            else:
                payload = json.loads(label_path.read_text())
                if isinstance(payload, dict):
                    part_names = part_names or payload.get("part_names")
                    payload = payload.get("face_labels")
                face_labels = payload
        except (ValueError, OSError) as error:
            raise ObjectError(f"could not read face labels {str(label_path)!r}: {error}") from None
    values = np.asarray(face_labels)
    if values.ndim != 1 or len(values) != face_count:
        raise ObjectError(f"{what} has {face_count} faces but {values.size} face labels were given "
                          f"(need exactly one label per face, in file order)")
    if values.dtype.kind in "US" or values.dtype == object:
        names = tuple(dict.fromkeys(str(v) for v in values))
        return np.array([names.index(str(v)) for v in values], dtype=np.int64), names
    if values.dtype.kind not in "iu" or (values < 0).any():
        raise ObjectError("integer face labels must be non-negative integers")
    labels = values.astype(np.int64)
    names = tuple(part_names) if part_names else tuple(f"part_{i}" for i in range(labels.max() + 1))
    if labels.max() >= len(names):
        raise ObjectError(f"face label {labels.max()} has no name; {len(names)} part names given")
    used = np.unique(labels)  # drop names that label no face, keeping order
    kept = tuple(names[i] for i in used)
    return np.searchsorted(used, labels).astype(np.int64), kept


def _cap_boundary_loops(vertices: np.ndarray, faces: np.ndarray):
    """Close an open part surface with one triangle fan per boundary loop (input for COACD)."""
    half_edges = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    present = set(map(tuple, half_edges.tolist()))
    next_vertex = {a: b for a, b in half_edges.tolist() if (b, a) not in present}
    new_vertices, new_faces, visited = [vertices], [faces], set()
    count = len(vertices)
    for start in list(next_vertex):
        loop, vertex = [], start
        while vertex is not None and vertex not in visited:
            visited.add(vertex)
            loop.append(vertex)
            vertex = next_vertex.get(vertex)
        if len(loop) < 3:
            continue
        new_vertices.append(vertices[loop].mean(axis=0, keepdims=True))
        new_faces.append(np.array([(loop[(i + 1) % len(loop)], loop[i], count)
                                   for i in range(len(loop))], dtype=np.int64))
        count += 1
    return np.vstack(new_vertices), np.vstack(new_faces)


def _cache_key(part_inputs, threshold, options, seed, scale) -> str:
    digest = hashlib.sha256()
    header = {"format": CACHE_FORMAT, "threshold": repr(float(threshold)), "seed": int(seed),
              "scale": repr(scale), "options": {k: repr(v) for k, v in sorted(options.items())},
              "coacd": getattr(coacd, "__version__", "1")}
    digest.update(json.dumps(header, sort_keys=True).encode())
    for name, vertices, faces in part_inputs:
        digest.update(name.encode() + b"\0")
        digest.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
        digest.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    return digest.hexdigest()


def _read_cache(path: Path):
    try:
        with np.load(path, allow_pickle=False) as data:
            offsets, points, parts = data["offsets"], data["points"], data["parts"]
    except (OSError, ValueError, KeyError):
        log.warning("ignoring unreadable COACD cache file %s", path)
        return None
    return tuple(ConvexPiece(points[offsets[i]:offsets[i + 1]], str(parts[i]))
                 for i in range(len(parts)))


def _write_cache(path: Path, pieces) -> None:
    offsets = np.cumsum([0] + [len(p.vertices_O) for p in pieces])
    buffer = io.BytesIO()
    np.savez(buffer, offsets=offsets, points=np.vstack([p.vertices_O for p in pieces]),
             parts=np.array([p.part for p in pieces]))
    write_atomic(path, buffer.getvalue())


def convex_decomposition(part_inputs, *, threshold: float, seed: int = 0, options=None,
                         cache_dir=None, scale=None) -> tuple[ConvexPiece, ...]:
    """COACD each closed part mesh separately, with an on-disk cache keyed by content.

    Args:
        part_inputs: [(part name, vertices (V, 3) in O, faces (F, 3))], each a closed surface.
        threshold: COACD concavity threshold (0.01 = the seed paper's fine setting, slow;
            0.05 = default, a few times faster and fewer pieces).
        options: extra `coacd.run_coacd` keyword arguments (e.g. max_convex_hull); its
            ``preprocess_mode`` defaults to `DEFAULT_PREPROCESS_MODE`.
    """
    options = {"preprocess_mode": DEFAULT_PREPROCESS_MODE, **(options or {})}
    cache_path = Path(cache_dir or default_cache_dir()) / (
        _cache_key(part_inputs, threshold, options, seed, scale) + ".npz")
    if cache_path.is_file():
        cached = _read_cache(cache_path)
        if cached is not None:
            log.info("COACD cache hit %s (%d pieces)", cache_path.name, len(cached))
            return cached
    coacd.set_log_level("error")
    pieces = []
    # On a terminal only (disable=None): a first import of a large mesh can take minutes.
    progress = tqdm(part_inputs, desc="convex pieces (COACD, first import of this mesh; cached after)",
                    unit="part", disable=None, leave=False)
    for name, vertices, faces in progress:
        progress.set_postfix_str(f"{name}: {len(faces)} faces")
        start = time.perf_counter()
        hulls = _coacd_with_retry(name, np.asarray(vertices, float), np.asarray(faces, int),
                                  dict(threshold=threshold, seed=seed, **options))
        pieces += [ConvexPiece(hull_vertices(np.asarray(hull_v, float)), name)
                   for hull_v, _ in hulls]
        log.info("COACD part %r: %d pieces in %.2f s (threshold %g)", name, len(hulls),
                 time.perf_counter() - start, threshold)
    _write_cache(cache_path, pieces)
    return tuple(pieces)


class _CoacdCrash(ObjectError):
    """COACD aborted its (child) process, e.g. on an assertion in its C++."""


# COACD's preprocessing ("auto": its manifold check, then a voxel remesh of anything it does not
# accept) remeshes even the closed, unioned volumes `_closed_mesh` gives it: on pybullet's
# random_urdfs it left the pieces 0.7 mm proud of the surface (median; up to 2.9 mm) and 10-13 %
# over the volume, and took 4-8x the time. The importer's own closing and union is what it is
# for, so it is off; a part COACD crashes on is decomposed once more with it on.
DEFAULT_PREPROCESS_MODE = "off"


def _coacd_with_retry(name: str, vertices: np.ndarray, faces: np.ndarray, options: dict) -> list:
    """`_isolated_coacd`; when COACD crashes, once more with the other preprocessing (off <->
    "auto"), with a warning: its manifold check and remeshing assert on some real meshes
    (pybullet's random_urdfs 456 and 797), and it may crash on others without them. The meshes
    given here are already closed volumes with their shells unioned (`_closed_mesh`). If the
    retry fails too, the first error is raised."""
    try:
        return _isolated_coacd(name, vertices, faces, options)
    except _CoacdCrash as error:
        mode = options.get("preprocess_mode", "auto")
        other = "auto" if mode == "off" else "off"
        log.warning("COACD crashed on part %r with preprocess_mode=%r; decomposing it again with "
                    "preprocess_mode=%r", name, mode, other)
        try:
            return _isolated_coacd(name, vertices, faces, {**options, "preprocess_mode": other})
        except ObjectError:
            raise error from None  # the crash that started it says what to fix


def _run_coacd(vertices: np.ndarray, faces: np.ndarray, options: dict) -> list:
    """COACD's hulls of one closed mesh, as [(vertices, faces)] numpy arrays."""
    return [(np.asarray(v, float), np.asarray(f, int))
            for v, f in coacd.run_coacd(coacd.Mesh(vertices, faces), **options)]


def _isolated_coacd(name: str, vertices: np.ndarray, faces: np.ndarray, options: dict) -> list:
    """`_run_coacd` in a forked child process where the platform can fork, so that a crash inside
    COACD (an assertion in its C++ aborts the whole process, e.g. on near-degenerate triangles)
    becomes an `ObjectError` that says what to fix instead of killing the caller. The child
    sends its hulls back through a pipe. Without ``os.fork`` (Windows) COACD runs in-process."""
    if not hasattr(os, "fork"):
        return _run_coacd(vertices, faces, options)
    read_end, write_end = os.pipe()
    with tempfile.TemporaryFile() as errors:  # the child's stderr: COACD's own assertion text
        pid = os.fork()
        if pid == 0:  # the child: decompose, send, leave without running the parent's exit handlers
            code = 0
            try:
                faulthandler.disable()  # a crash here is reported by the parent, not as a traceback dump
                os.dup2(errors.fileno(), 2)
                os.close(read_end)
                payload = pickle.dumps(_run_coacd(vertices, faces, options))
            except BaseException as error:  # noqa: BLE001 - the parent re-raises it as an ObjectError
                payload, code = pickle.dumps(f"{type(error).__name__}: {error}"), 3
            try:
                with os.fdopen(write_end, "wb") as pipe:
                    pipe.write(payload)
            finally:
                os._exit(code)
        os.close(write_end)
        with os.fdopen(read_end, "rb") as pipe:
            payload = pipe.read()
        _, status = os.waitpid(pid, 0)
        errors.seek(0)
        said = [line.strip() for line in errors.read().decode(errors="replace").splitlines() if line.strip()]
    if os.WIFSIGNALED(status):
        detail = f"; it said: {said[-1][-160:]}" if said else ""
        raise _CoacdCrash(
            f"COACD crashed on part {name!r} (signal {os.WTERMSIG(status)}: an internal assertion, usually on "
            "near-degenerate or self-intersecting triangles); clean the mesh (remesh it, or merge near-duplicate "
            f"vertices and drop degenerate faces) and import it again{detail}")
    result = pickle.loads(payload) if payload else "no output"
    if os.WEXITSTATUS(status) != 0 or isinstance(result, str):
        raise ObjectError(f"COACD failed on part {name!r}: {result}")
    return result


def _mesh_part_inputs(path, part_files, repair):
    """Read the main file and/or part files as closed meshes: [(name, vertices, faces, source)]."""
    sources = ([(DEFAULT_PART, path)] if path is not None else []) + list((part_files or {}).items())
    if not sources:
        raise ObjectError("give a mesh path, part files, or both")
    names = [name for name, _ in sources]
    if len(set(names)) != len(names):
        raise ObjectError(f"part names must be unique; got {names} (the main mesh is "
                          f"{DEFAULT_PART!r} when part files are also given)")
    parts = []
    for name, source in sources:
        vertices, faces = _read_mesh(source)
        vertices, faces, _ = _closed_mesh(vertices, faces, np.zeros(len(faces), np.int64),
                                          f"mesh {str(source)!r}", repair)
        parts.append((name, vertices, faces, str(source)))
    return parts


def import_mesh(path=None, *, scale: float | None = None, part_files: dict | None = None,
                face_labels=None, part_names=None, coacd_threshold: float = 0.05,
                cache_dir=None, density_kg_m3: float = 500.0, repair: bool = False,
                seed: int = 0, coacd_options: dict | None = None,
                allow_disconnected: bool = False) -> ObjectInstance:
    """Import a mesh file as an object in frame O (recentred to its bbox centre, metres).

    Args:
        path: the mesh (OBJ/STL/PLY/GLB). With `part_files` it becomes part "body"; may be None
            if part files are given.
        scale: multiply coordinates by this (e.g. 0.001 for millimetres). Required when the
            largest extent is outside 1 cm - 1 m.
        part_files: {part name: mesh path}, each a closed mesh; they are unioned, and every face
            of the result is labelled by the file it came from.
        face_labels: one label per face of `path` (names or ints; list/array, or a .npy/.json
            file; .json may be {"part_names": [...], "face_labels": [...]}, as export writes).
        part_names: names for integer labels (default part_0, part_1, ...).
        coacd_threshold: COACD concavity threshold; 0.01 is finer and several times slower.
        cache_dir: COACD cache folder (default `default_cache_dir()`).
        repair: try trimesh hole filling on open meshes instead of failing.
        seed: COACD seed.
        coacd_options: extra `coacd.run_coacd` keyword arguments.
        allow_disconnected: import a mesh of solids with a gap between them (else refused,
            naming the gap: they would be simulated as one rigid body).
    """
    if face_labels is not None and part_files:
        raise ObjectError("give either part_files or face_labels, not both")
    parts = _mesh_part_inputs(path, part_files, repair)
    lo, hi = np.vstack([p[1] for p in parts]).min(axis=0), np.vstack([p[1] for p in parts]).max(axis=0)
    what = ", ".join(p[3] for p in parts)
    factor = _resolve_scale(float((hi - lo).max()), scale, what)
    center = 0.5 * (lo + hi) * factor
    parts = [(name, v * factor - center, f, src) for name, v, f, src in parts]
    if len(parts) > 1:
        manifolds = []
        for _, vertices, faces, source in parts:
            solid = manifold3d.Manifold(manifold3d.Mesh64(
                vert_properties=np.ascontiguousarray(vertices), tri_verts=faces.astype(np.uint32)))
            if solid.status() != manifold3d.Error.NoError:
                raise ObjectError(f"mesh {source!r} is not a manifold solid ({solid.status()})")
            manifolds.append(solid.as_original())
        vertices, faces, labels = union_labelled(manifolds, list(range(len(parts))))
        names = tuple(p[0] for p in parts)
        part_inputs = [(name, v, f) for name, v, f, _ in parts]
    else:
        _, vertices, faces, _ = parts[0]
        labels, names = np.zeros(len(faces), np.int64), (DEFAULT_PART,)
        if face_labels is not None:
            raw_vertices, raw_faces = _read_mesh(path)
            labels, names = _parse_face_labels(face_labels, part_names, len(raw_faces), what)
            raw_vertices, faces, labels = _closed_mesh(raw_vertices, raw_faces, labels, what, repair)
            vertices = raw_vertices * factor - center
        part_inputs = [(name, *_cap_boundary_loops(vertices, faces[labels == index]))
                       if len(names) > 1 else (name, vertices, faces)
                       for index, name in enumerate(names)]
    check_connected(vertices, faces, labels, names, what, allow_disconnected)
    pieces = convex_decomposition(part_inputs, threshold=coacd_threshold, seed=seed,
                                  options=coacd_options, cache_dir=cache_dir, scale=factor)
    digest = hashlib.sha256(np.ascontiguousarray(vertices).tobytes() + faces.tobytes()
                            + labels.tobytes() + json.dumps(names).encode()).hexdigest()[:8]
    options = _import_options(factor, part_files, face_labels, part_names, coacd_threshold,
                              density_kg_m3, repair, seed, coacd_options, allow_disconnected)
    return instance_from_mesh(object_id=f"mesh-{digest}", category="imported", seed=None,
                              params={"scale": factor, "import": options, "source_offset_m": center.tolist()},
                              vertices_O=vertices, faces=faces,
                              face_labels=labels, part_names=names, convex_pieces=pieces,
                              density_kg_m3=density_kg_m3, source=what)


def _import_options(scale, part_files, face_labels, part_names, coacd_threshold, density_kg_m3, repair,
                    seed, coacd_options, allow_disconnected) -> dict:
    """The `import_mesh` keywords that rebuild this import from its files (paths made absolute;
    face labels given inline cannot be named and are left out)."""
    options = {"scale": float(scale), "coacd_threshold": float(coacd_threshold), "seed": int(seed),
               "density_kg_m3": float(density_kg_m3), "repair": bool(repair)}
    if coacd_options:
        options["coacd_options"] = dict(coacd_options)
    if allow_disconnected:
        options["allow_disconnected"] = True
    if part_files:
        options["part_files"] = {name: str(Path(p).resolve()) for name, p in part_files.items()}
    if isinstance(face_labels, (str, Path)):
        options["face_labels"] = str(Path(face_labels).resolve())
    if part_names:
        options["part_names"] = list(part_names)
    return options


def load_object(ref, *, scale: float | None = None, seed: int = 0, part_files=None,
                face_labels=None, coacd_threshold: float = 0.05, cache_dir=None,
                **import_options) -> ObjectInstance:
    """Load any object reference.

    Args:
        ref: a library id ("mug-s3-1a2b3c4d": regenerated, hash checked), a category name
            ("mug": make_object(ref, seed)), a mesh path (imported with `import_mesh`), or a
            folder written by `export_object` (read back as is, no COACD).
        import_options: further `import_mesh` keywords (part_names, repair, density_kg_m3, ...).
    """
    text = str(ref)
    if Path(text).is_dir():
        return load_exported(text)
    is_path = isinstance(ref, Path) or text.lower().endswith(MESH_SUFFIXES) or os.sep in text
    if is_path or Path(text).is_file():
        return import_mesh(text, scale=scale, part_files=part_files, face_labels=face_labels,
                           coacd_threshold=coacd_threshold, cache_dir=cache_dir, **import_options)
    if text in list_categories():
        return make_object(text, seed)
    if LIBRARY_ID_PATTERN.match(text):
        return object_from_id(text)
    if text.startswith("mesh-"):
        raise ObjectError(f"{text!r} is an imported-mesh id; load the original mesh file instead")
    raise ObjectError(f"{text!r} is not a category, a library object id (e.g. mug-s3-1a2b3c4d) or "
                      f"a mesh file; categories: {', '.join(list_categories())}")


def load_exported(folder) -> ObjectInstance:
    """Read back a folder written by `export_object` (mesh, labels, pieces and meta) as is."""
    folder = Path(folder)
    missing = [name for name in ("mesh.obj", "face_labels.json", "pieces.json", "meta.json")
               if not (folder / name).is_file()]
    if missing:
        raise ObjectError(f"{str(folder)!r} is not an exported object folder: missing {missing}")
    meta = json.loads((folder / "meta.json").read_text())
    labels = json.loads((folder / "face_labels.json").read_text())
    vertices, faces = _read_mesh(folder / "mesh.obj")
    if len(labels["face_labels"]) != len(faces):
        raise ObjectError(f"{folder}: face_labels.json does not match mesh.obj; re-export it")
    pieces = tuple(ConvexPiece(_read_mesh(folder / entry["file"])[0], entry["part"])
                   for entry in json.loads((folder / "pieces.json").read_text()))
    return instance_from_mesh(
        object_id=meta["object_id"], category=meta["category"], seed=meta["seed"],
        params=meta["params"], vertices_O=vertices, faces=faces,
        face_labels=np.asarray(labels["face_labels"], np.int64), part_names=labels["part_names"],
        convex_pieces=pieces, density_kg_m3=meta["density_kg_m3"], source=str(folder))
