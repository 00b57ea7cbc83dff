"""Specification of graspopt.objects: the procedural library, mesh import, COACD cache and CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from graspopt.objects import (
    ObjectError, category_info, export_object, import_mesh, list_categories, load_object, main,
    make_object, sample_surface)

FIXTURES = Path(__file__).parent / "fixtures" / "meshes"
SEEDS = (0, 1, 2)
# Small COACD settings so that a decomposition takes well under a second in tests.
FAST_COACD = {"preprocess_resolution": 20, "resolution": 500, "mcts_iterations": 30,
              "mcts_nodes": 10, "max_convex_hull": 4}
CATEGORIES = list_categories()
OPEN_VESSELS = ("bowl", "cup", "mug", "pan")


@pytest.fixture(scope="module")
def library_objects():
    return {(c, s): make_object(c, s) for c in CATEGORIES for s in SEEDS}


def _covered_distance_m(points: np.ndarray, pieces) -> np.ndarray:
    """Max plane violation to the best piece: <= 0 inside some piece (a lower bound otherwise)."""
    best = np.full(len(points), np.inf)
    for piece in pieces:
        planes = piece.halfspaces()
        violation = (points @ planes[:, :3].T + planes[:, 3]).max(axis=1)
        best = np.minimum(best, violation)
    return best


def test_library_has_at_least_18_categories_each_with_two_or_more_parts():
    info = category_info()
    names = [entry["name"] for entry in info]
    assert len(info) >= 18 and len(set(names)) == len(names)
    for entry in info:
        assert len(entry["parts"]) >= 2, entry["name"]
        assert all(lo < hi for lo, hi in entry["dimension_ranges_m"].values())


@pytest.mark.parametrize("category", CATEGORIES)
def test_every_category_is_a_watertight_volume_with_every_face_labelled(category, library_objects):
    for seed in SEEDS:
        obj = library_objects[category, seed]
        assert obj.mesh.is_watertight and obj.mesh.is_volume, obj.object_id
        assert obj.face_labels.shape == (len(obj.faces),)
        assert obj.face_labels.min() >= 0 and obj.face_labels.max() < len(obj.part_names)
        present = {obj.part_names[i] for i in np.unique(obj.face_labels)}
        assert present == set(obj.part_names), f"{obj.object_id} misses {set(obj.part_names) - present}"
        assert {piece.part for piece in obj.convex_pieces} == set(obj.part_names)
        assert len(obj.convex_pieces) <= 32


@pytest.mark.parametrize("category", CATEGORIES)
def test_object_frame_is_the_bbox_centre_and_extents_are_graspable(category, library_objects):
    for seed in SEEDS:
        obj = library_objects[category, seed]
        lo, hi = obj.vertices_O.min(axis=0), obj.vertices_O.max(axis=0)
        np.testing.assert_allclose(lo + hi, 0.0, atol=1e-9)
        assert 0.05 <= obj.extent_m.max() <= 0.35, (obj.object_id, obj.extent_m)


@pytest.mark.parametrize("category", CATEGORIES)
def test_convex_pieces_cover_the_surface_and_do_not_stick_out(category, library_objects):
    for seed in SEEDS:
        obj = library_objects[category, seed]
        samples = sample_surface(obj, 2000, seed=seed)
        distance = _covered_distance_m(samples.points_O, obj.convex_pieces)
        assert (distance <= 1e-3).mean() >= 0.99, obj.object_id
        for index, piece in enumerate(obj.convex_pieces):
            points, _ = trimesh.sample.sample_surface(piece.hull_mesh(), 30, seed=index)
            signed = trimesh.proximity.signed_distance(obj.mesh, points)  # > 0 inside
            assert signed.min() >= -2e-3, f"{obj.object_id} piece {index} ({piece.part})"


@pytest.mark.parametrize("category", CATEGORIES)
def test_surface_sample_labels_agree_with_the_nearest_face(category, library_objects):
    obj = library_objects[category, 0]
    samples = sample_surface(obj, 1000, seed=3)
    np.testing.assert_array_equal(samples.labels, obj.face_labels[samples.face_index])
    _, _, nearest_face = trimesh.proximity.closest_point(obj.mesh, samples.points_O)
    assert (obj.face_labels[nearest_face] == samples.labels).mean() >= 0.99
    np.testing.assert_allclose(np.linalg.norm(samples.normals_O, axis=1), 1.0, atol=1e-9)
    outside = ~obj.mesh.contains(samples.points_O + 5e-4 * samples.normals_O)
    assert outside.mean() >= 0.98, "normals must point out of the solid"


@pytest.mark.parametrize("category", CATEGORIES)
def test_dimensions_vary_with_seed_and_stay_in_declared_ranges(category, library_objects):
    ranges = next(e for e in category_info() if e["name"] == category)["dimension_ranges_m"]
    params = [library_objects[category, seed].params for seed in SEEDS]
    for sampled in params:
        assert set(sampled) == set(ranges)
        assert all(ranges[k][0] <= v <= ranges[k][1] for k, v in sampled.items())
    for name in ranges:
        assert len({round(p[name], 12) for p in params}) == len(SEEDS), name
    ids = {library_objects[category, seed].object_id for seed in SEEDS}
    assert len(ids) == len(SEEDS)
    extents = [library_objects[category, seed].extent_m for seed in SEEDS]
    assert not np.allclose(extents[0], extents[1])


def test_same_seed_gives_identical_mesh_and_id():
    first, second = make_object("mug", 5), make_object("mug", 5)
    assert first.object_id == second.object_id and first.object_id.startswith("mug-s5-")
    np.testing.assert_array_equal(first.vertices_O, second.vertices_O)
    np.testing.assert_array_equal(first.faces, second.faces)
    np.testing.assert_array_equal(first.face_labels, second.face_labels)


def test_library_ids_and_category_names_round_trip_through_load_object():
    obj = make_object("teapot", 4)
    again = load_object(obj.object_id)
    assert again.object_id == obj.object_id
    np.testing.assert_array_equal(again.vertices_O, obj.vertices_O)
    assert load_object("teapot", seed=4).object_id == obj.object_id
    with pytest.raises(ObjectError, match="does not match this library version"):
        load_object(obj.object_id[:-8] + "00000000")
    with pytest.raises(ObjectError, match="known categories: .*mug"):
        make_object("mugg")
    with pytest.raises(ObjectError, match="not a category"):
        load_object("no such thing")


@pytest.mark.parametrize("category", CATEGORIES)
def test_mass_properties_are_liftable_and_physical(category, library_objects):
    for seed in SEEDS:
        obj = library_objects[category, seed]
        assert 0.05 <= obj.mass_kg <= 1.0, (obj.object_id, obj.mass_kg)
        np.testing.assert_allclose(obj.inertia_O, obj.inertia_O.T, atol=1e-12)
        assert np.linalg.eigvalsh(obj.inertia_O).min() > 0.0
        if category in OPEN_VESSELS:  # the COM of a hollow vessel lies in its cavity
            assert obj.mesh.convex_hull.contains(obj.com_O[None])[0], obj.object_id
        else:
            assert obj.mesh.contains(obj.com_O[None])[0], obj.object_id
        np.testing.assert_allclose(obj.mass_kg, obj.mesh.volume * obj.density_kg_m3, rtol=1e-9)


def test_part_meshes_and_pieces_are_available_by_name():
    mug = make_object("mug", 0)
    handle = mug.part_mesh("handle")
    assert 0 < len(handle.faces) < len(mug.faces)
    assert all(piece.part == "handle" for piece in mug.part_pieces("handle"))
    with pytest.raises(ObjectError, match="its parts are"):
        mug.part_mesh("spout")


def test_export_writes_mesh_labels_pieces_and_meta(tmp_path):
    obj = make_object("pot", 1)
    written = export_object(obj, tmp_path)
    mesh = trimesh.load(written["mesh"], force="mesh", process=False)
    assert len(mesh.faces) == len(obj.faces)
    labels = json.loads(written["face_labels"].read_text())
    assert labels["part_names"] == list(obj.part_names) and len(labels["face_labels"]) == len(obj.faces)
    pieces = json.loads(written["pieces"].read_text())
    assert len(pieces) == len(obj.convex_pieces)
    assert all(trimesh.load(tmp_path / p["file"], force="mesh").is_volume for p in pieces)
    meta = json.loads(written["meta"].read_text())
    assert meta["object_id"] == obj.object_id and meta["part_names"] == list(obj.part_names)
    assert not list(tmp_path.rglob("*.tmp")), "atomic writes leave no temporary files"
    again = load_object(tmp_path)
    assert again.object_id == obj.object_id and again.part_names == obj.part_names
    np.testing.assert_allclose(again.vertices_O, obj.vertices_O, atol=1e-8)
    np.testing.assert_array_equal(again.face_labels, obj.face_labels)
    assert np.isclose(again.mass_kg, obj.mass_kg, rtol=1e-6)


def test_import_with_part_files_labels_faces_by_file(tmp_path):
    obj = import_mesh(FIXTURES / "peg_body.obj", part_files={"handle": FIXTURES / "peg_handle.obj"},
                      cache_dir=tmp_path, coacd_options=FAST_COACD)
    assert obj.part_names == ("body", "handle") and obj.mesh.is_volume
    assert set(np.unique(obj.face_labels)) == {0, 1}
    assert {piece.part for piece in obj.convex_pieces} == {"body", "handle"}
    np.testing.assert_allclose(obj.vertices_O.min(axis=0) + obj.vertices_O.max(axis=0), 0, atol=1e-9)
    assert obj.object_id.startswith("mesh-") and obj.seed is None


def test_import_with_per_face_labels_and_without_labels(tmp_path):
    labelled = load_object(FIXTURES / "peg.obj", face_labels=FIXTURES / "peg_labels.json",
                           cache_dir=tmp_path, coacd_options=FAST_COACD)
    assert labelled.part_names == ("body", "handle")
    names = json.loads((FIXTURES / "peg_labels.json").read_text())
    handle_share = names.count("handle") / len(names)
    assert np.isclose((labelled.face_labels == 1).mean(), handle_share)
    plain = import_mesh(FIXTURES / "peg.obj", cache_dir=tmp_path, coacd_options=FAST_COACD)
    assert plain.part_names == ("body",) and (plain.face_labels == 0).all()
    samples = sample_surface(plain, 2000)
    assert (_covered_distance_m(samples.points_O, plain.convex_pieces) <= 2e-3).mean() >= 0.95
    with pytest.raises(ObjectError, match="faces but 3 face labels"):
        import_mesh(FIXTURES / "peg.obj", face_labels=["body"] * 3, cache_dir=tmp_path)


@pytest.mark.parametrize("extent_m, suggested, not_suggested", [
    (80.0, ["millimetres pass --scale 0.001", "centimetres pass --scale 0.01"], ["inches"]),
    (5.0, ["centimetres pass --scale 0.01", "inches pass --scale 0.0254"], ["millimetres"]),
    (0.002, ["pass --scale S"], ["millimetres", "centimetres"]),
])
def test_the_units_hint_names_only_units_that_bring_the_object_to_a_graspable_size(extent_m, suggested, not_suggested):
    from graspopt.objects.importer import _resolve_scale

    with pytest.raises(ObjectError) as excinfo:
        _resolve_scale(extent_m, None, "scan.stl")
    message = str(excinfo.value)
    assert all(text in message for text in suggested) and not any(text in message for text in not_suggested)


def test_import_rejects_wrong_units_and_accepts_scale(tmp_path):
    with pytest.raises(ObjectError, match=r"extent 40 .*--scale 0\.001"):
        import_mesh(FIXTURES / "cube_mm.stl", cache_dir=tmp_path)
    cube = import_mesh(FIXTURES / "cube_mm.stl", scale=0.001, cache_dir=tmp_path,
                       coacd_options=FAST_COACD)
    np.testing.assert_allclose(cube.extent_m, 0.04, atol=1e-9)


@pytest.mark.parametrize("name, message", [
    ("empty.obj", "contains no triangles"), ("nan_vertex.obj", "NaN or infinite"),
    ("open_box.obj", "not a closed .* 4 open boundary edges"), ("garbage.glb", "could not read"),
    ("missing.obj", "does not exist")])
def test_import_reports_broken_meshes_clearly(name, message, tmp_path):
    with pytest.raises(ObjectError, match=message):
        import_mesh(FIXTURES / name, cache_dir=tmp_path)


def test_import_repair_closes_a_simple_hole(tmp_path):
    obj = import_mesh(FIXTURES / "open_box.obj", repair=True, cache_dir=tmp_path,
                      coacd_options=FAST_COACD)
    assert obj.mesh.is_volume and np.isclose(obj.mesh.volume, 0.05 ** 3)


def test_a_closed_mesh_wound_inside_out_is_named_so_and_repair_flips_it(tmp_path):
    path = tmp_path / "inverted.obj"
    box = trimesh.creation.box((0.06, 0.05, 0.04))
    box.invert()
    box.export(path)
    with pytest.raises(ObjectError, match="closed but inside out .* pass --repair to flip it") as excinfo:
        import_mesh(path, cache_dir=tmp_path)
    assert "cannot help" not in str(excinfo.value)
    obj = import_mesh(path, repair=True, cache_dir=tmp_path, coacd_options=FAST_COACD)
    assert obj.mesh.is_volume and np.isclose(obj.mesh.volume, 0.06 * 0.05 * 0.04)


def test_faces_with_a_repeated_vertex_are_dropped_so_a_closed_mesh_imports(tmp_path):
    box = trimesh.creation.box((0.06, 0.05, 0.04))
    faces = np.vstack([box.faces, [[0, 0, 1], [2, 2, 2], [3, 4, 3]]])
    path = tmp_path / "degenerate.obj"
    trimesh.Trimesh(box.vertices, faces, process=False).export(path)
    obj = import_mesh(path, cache_dir=tmp_path, coacd_options=FAST_COACD)
    assert len(obj.faces) == len(box.faces) and np.isclose(obj.mesh.volume, 0.06 * 0.05 * 0.04)


def test_the_shift_to_the_bounding_box_centre_is_kept_to_map_back_to_the_file(tmp_path):
    path = tmp_path / "far.obj"
    trimesh.creation.box((0.06, 0.05, 0.04)).apply_translation([2.0, 0.0, 0.5]).export(path)
    obj = import_mesh(path, cache_dir=tmp_path, coacd_options=FAST_COACD)
    np.testing.assert_allclose(obj.params["source_offset_m"], [2.0, 0.0, 0.5], atol=1e-12)
    file_vertices = trimesh.load(path, force="mesh", process=False).vertices
    np.testing.assert_allclose(np.sort(obj.vertices_O + obj.params["source_offset_m"], axis=0)[[0, -1]],
                               np.sort(file_vertices, axis=0)[[0, -1]], atol=1e-12)


def test_a_folder_given_as_a_mesh_file_is_called_a_folder(tmp_path):
    with pytest.raises(ObjectError, match="is a folder, not a mesh file"):
        import_mesh(tmp_path, cache_dir=tmp_path)


def test_a_point_cloud_given_as_a_mesh_file_is_called_a_point_cloud(tmp_path):
    np.save(tmp_path / "cloud.npy", np.random.default_rng(0).random((64, 3)))
    with pytest.raises(ObjectError, match="is a point cloud, not a mesh"):
        import_mesh(tmp_path / "cloud.npy", cache_dir=tmp_path)


def test_exporting_into_a_used_folder_leaves_no_stale_piece_files(tmp_path):
    export_object(make_object("mug", 0), tmp_path / "out")
    export_object(make_object("can", 0), tmp_path / "out")
    reloaded = load_object(str(tmp_path / "out"))
    assert len(list((tmp_path / "out" / "pieces").glob("*.obj"))) == len(reloaded.convex_pieces)
    assert reloaded.object_id == make_object("can", 0).object_id


def test_coacd_cache_makes_the_second_load_skip_the_decomposition_and_match(tmp_path, monkeypatch):
    from graspopt.objects import importer

    kwargs = dict(face_labels=FIXTURES / "peg_labels.json", cache_dir=tmp_path,
                  coacd_options=FAST_COACD, coacd_threshold=0.05)
    first = import_mesh(FIXTURES / "peg.obj", **kwargs)
    assert len(list(tmp_path.glob("*.npz"))) == 1

    def no_decomposition(*args, **kwargs):
        raise AssertionError("COACD ran again although its result is cached")

    monkeypatch.setattr(importer.coacd, "run_coacd", no_decomposition)
    second = import_mesh(FIXTURES / "peg.obj", **kwargs)
    monkeypatch.undo()
    assert [p.part for p in first.convex_pieces] == [p.part for p in second.convex_pieces]
    for a, b in zip(first.convex_pieces, second.convex_pieces):
        np.testing.assert_array_equal(a.vertices_O, b.vertices_O)
    import_mesh(FIXTURES / "peg.obj", **{**kwargs, "coacd_threshold": 0.2})
    assert len(list(tmp_path.glob("*.npz"))) == 2, "a different threshold is a different entry"


@pytest.mark.parametrize("crashes_with", ["off", "auto"])
def test_a_mesh_coacd_crashes_on_is_decomposed_again_with_the_other_preprocessing(tmp_path, monkeypatch, caplog,
                                                                                   crashes_with):
    """COACD's manifold check asserts on some real meshes (pybullet's random_urdfs 456 and 797,
    once closed and unioned), and it may crash without it on others: the part is decomposed
    again with the other preprocess_mode, with a warning."""
    import os

    from graspopt.objects import importer

    real = importer.coacd.run_coacd

    def crashing(mesh, **kwargs):  # runs in COACD's child process
        if kwargs["preprocess_mode"] == crashes_with:
            os.abort()
        return real(mesh, **kwargs)

    monkeypatch.setattr(importer.coacd, "run_coacd", crashing)
    options = {**FAST_COACD, "preprocess_mode": crashes_with}
    with caplog.at_level("WARNING", logger=importer.log.name):
        obj = import_mesh(FIXTURES / "peg.obj", cache_dir=tmp_path, coacd_options=options)
    assert obj.convex_pieces  # only the retry can have made them
    other = "auto" if crashes_with == "off" else "off"
    assert f"crashed on part 'body' with preprocess_mode='{crashes_with}'; decomposing it again with " \
           f"preprocess_mode='{other}'" in caplog.text


def test_the_importers_closed_volume_is_decomposed_without_coacd_preprocessing(tmp_path, monkeypatch):
    """COACD's voxel remesh would leave the pieces proud of the surface (0.7 mm on pybullet's
    random_urdfs, docs/benchmarks.md); the importer has closed and unioned the mesh already."""
    from graspopt.objects import importer

    real = importer.coacd.run_coacd

    def spy(mesh, **kwargs):  # runs in COACD's child process: it answers through the pieces
        return real(mesh, **kwargs) if kwargs.get("preprocess_mode") == "off" else []

    monkeypatch.setattr(importer.coacd, "run_coacd", spy)
    obj = import_mesh(FIXTURES / "peg.obj", cache_dir=tmp_path, coacd_options=FAST_COACD)
    assert obj.convex_pieces, "COACD was run with its preprocessing on"


@pytest.mark.parametrize("failure", ["abort", "raise"])
def test_a_crash_inside_coacd_becomes_a_clear_error_and_the_caller_lives_on(tmp_path, monkeypatch, capfd, failure):
    """COACD's C++ asserts on some real meshes and aborts its process: it runs in a child, whose
    assertion text is quoted in the error instead of landing on the caller's terminal."""
    import os

    from graspopt.objects import importer

    def broken(*args, **kwargs):
        if failure == "abort":
            os.write(2, b"intersection.h:664: isect2: Assertion `d0 != d2' failed.\n")
            os.abort()  # what a failed assertion inside COACD does
        raise RuntimeError("bad triangle")

    monkeypatch.setattr(importer.coacd, "run_coacd", broken)
    expected = "COACD crashed on part '[a-z_]+' .*clean the mesh.*it said: .*Assertion" if failure == "abort" \
        else "COACD failed.*bad triangle"
    capfd.readouterr()
    with pytest.raises(ObjectError, match=expected):
        import_mesh(FIXTURES / "peg.obj", face_labels=FIXTURES / "peg_labels.json", cache_dir=tmp_path,
                    coacd_options=FAST_COACD)
    assert "Assertion" not in capfd.readouterr().err
    monkeypatch.undo()
    obj = import_mesh(FIXTURES / "peg.obj", face_labels=FIXTURES / "peg_labels.json", cache_dir=tmp_path,
                      coacd_options=FAST_COACD)
    assert obj.convex_pieces and not list(tmp_path.glob("*.npz.tmp*"))


def test_cli_lists_exports_and_reports_user_errors(tmp_path, capsys):
    assert main(["--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert {entry["name"] for entry in listed} == set(CATEGORIES)
    assert main(["--export", "can", "--seed", "2", "--out", str(tmp_path / "can")]) == 0
    assert json.loads((tmp_path / "can" / "meta.json").read_text())["category"] == "can"
    capsys.readouterr()
    assert main(["--import", str(FIXTURES / "cube_mm.stl"), "--out", str(tmp_path / "x")]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("error:") and "--scale" in error and "\n" not in error


@pytest.mark.parametrize("category", ["mug", "cup"])
def test_mug_and_cup_are_open_hollow_vessels_with_a_thin_rim(category, library_objects):
    for seed in SEEDS:
        obj = library_objects[category, seed]
        wall_m, height_m = obj.params["wall_thickness"], obj.extent_m[2]
        base = obj.part_pieces("base")[0].vertices_O
        axis_O = 0.5 * (base.min(axis=0) + base.max(axis=0))  # the vessel axis passes here
        z_floor = obj.vertices_O[:, 2].min() + obj.params["base_height"]
        probes = np.array([[axis_O[0], axis_O[1], z] for z in
                           (z_floor + 0.002, 0.0, obj.vertices_O[:, 2].max() - 0.001)])
        assert not obj.mesh.contains(probes).any(), f"{obj.object_id}: the cavity must be empty"
        samples = sample_surface(obj, 4000, seed=seed)
        rim = samples.labels == obj.part_index("rim")
        radius = np.linalg.norm(samples.points_O[:, :2] - axis_O[:2], axis=1)
        assert np.ptp(radius[rim]) <= 1.5 * wall_m + 0.01, "rim = both faces of the thin wall"
        rim_z = samples.points_O[rim, 2] - obj.vertices_O[:, 2].min()
        assert height_m - rim_z.min() <= obj.params["rim_height"] + 1e-6
        # Assumes: the Panda opens 8 cm, so the rim wall (not the whole vessel) is its grasp.
        assert wall_m < 0.08 < 2 * radius[rim].max() + 0.02
        if "handle" in obj.part_names:
            handle = samples.labels == obj.part_index("handle")
            inner_radius_m = 0.5 * (obj.extent_m[1]) - wall_m
            assert radius[handle].min() >= inner_radius_m, "the handle must not enter the cavity"


def _winding_number(triangles: np.ndarray, point: np.ndarray) -> float:
    """Exact generalised winding number of a closed triangle soup about `point` (1 inside)."""
    a, b, c = (triangles[:, k] - point for k in range(3))
    la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
    numerator = np.einsum("ij,ij->i", a, np.cross(b, c))
    denominator = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc
                   + np.einsum("ij,ij->i", b, c) * la + np.einsum("ij,ij->i", c, a) * lb)
    return float(2.0 * np.arctan2(numerator, denominator).sum() / (4.0 * np.pi))


@pytest.mark.parametrize("category", OPEN_VESSELS)
def test_segmented_walls_leave_no_internal_faces(category, library_objects):
    """A face with solid in front of it is a crack left by the union, not surface."""
    for seed in SEEDS:
        mesh = library_objects[category, seed].mesh
        probes = mesh.triangles_center + 1e-6 * mesh.face_normals
        internal = np.array([_winding_number(mesh.triangles, p) > 0.5 for p in probes])
        assert mesh.area_faces[internal].sum() < 1e-7, (category, seed, int(internal.sum()))


# --- Importer: closed shells are unioned, separate solids refused ---------------------------------

def _box(size_m, at_m=(0.0, 0.0, 0.0)):
    box = trimesh.creation.box((size_m, size_m, size_m))
    box.apply_translation(at_m)
    return box


def _write(path, *meshes, merge=False):
    mesh = trimesh.util.concatenate(list(meshes))
    if merge:
        mesh.merge_vertices()
    mesh.export(path)
    return path


def test_overlapping_closed_shells_are_unioned_so_the_mass_counts_the_overlap_once(tmp_path):
    # Two 4 cm cubes, 2 cm through each other: 96 cm^3 of solid, not 128.
    path = _write(tmp_path / "overlap.obj", _box(0.04), _box(0.04, (0.02, 0.0, 0.0)))
    obj = import_mesh(path, cache_dir=tmp_path, coacd_options=FAST_COACD)
    assert obj.mesh.is_volume and len(obj.mesh.split(only_watertight=False)) == 1
    assert obj.mass_kg == pytest.approx(500.0 * 96e-6, rel=1e-9)


@pytest.mark.parametrize("offset_m, volume_m3", [((0.04, 0.04, 0.0), 128e-6), ((0.04, 0.0, 0.0), 128e-6)])
def test_closed_shells_sharing_edges_are_unioned_not_sent_to_repair(tmp_path, offset_m, volume_m3):
    # Cubes meeting along an edge, or face to face: edges shared by four faces (non-manifold), no holes.
    path = _write(tmp_path / "touching.obj", _box(0.04), _box(0.04, offset_m), merge=True)
    raw = trimesh.load(path, process=False)
    assert not raw.is_watertight  # the old importer said "pass --repair", which cannot fix this
    obj = import_mesh(path, cache_dir=tmp_path, coacd_options=FAST_COACD)
    assert obj.mesh.is_volume and obj.mesh.volume == pytest.approx(volume_m3, rel=1e-9)


def test_faces_out_of_orientation_get_a_hint_that_fits(tmp_path):
    box = _box(0.04)
    faces = box.faces.copy()
    faces[0] = faces[0][::-1]
    path = tmp_path / "flipped.obj"
    trimesh.Trimesh(box.vertices, faces, process=False).export(path)
    with pytest.raises(ObjectError, match="no holes but its faces are not consistently oriented; pass --repair"):
        import_mesh(path, cache_dir=tmp_path)
    assert import_mesh(path, repair=True, cache_dir=tmp_path, coacd_options=FAST_COACD).mesh.is_volume


def test_parts_with_a_gap_are_refused_naming_the_gap_unless_allowed(tmp_path, capsys):
    body = _write(tmp_path / "body.obj", _box(0.04))
    handle = _write(tmp_path / "handle.obj", _box(0.02, (0.04, 0.0, 0.0)))  # 1 cm clear of the body
    with pytest.raises(ObjectError, match=r"2 separate solids: parts body and handle are 10\.00 mm apart"):
        import_mesh(body, part_files={"handle": handle}, cache_dir=tmp_path)
    obj = import_mesh(body, part_files={"handle": handle}, cache_dir=tmp_path, coacd_options=FAST_COACD,
                      allow_disconnected=True)
    assert obj.part_names == ("body", "handle") and obj.params["import"]["allow_disconnected"] is True
    one_file = _write(tmp_path / "apart.obj", _box(0.04), _box(0.02, (0.04, 0.0, 0.0)))
    assert main(["--import", str(one_file), "--out", str(tmp_path / "x")]) == 2
    error = capsys.readouterr().err.strip()
    assert "10.00 mm apart" in error and "--allow-disconnected" in error and "\n" not in error
    assert main(["--import", str(one_file), "--allow-disconnected", "--out", str(tmp_path / "x")]) == 0
    # Touching parts are one body: no refusal.
    flush = _write(tmp_path / "flush.obj", _box(0.02, (0.03, 0.0, 0.0)))
    assert import_mesh(body, part_files={"handle": flush}, cache_dir=tmp_path, coacd_options=FAST_COACD).mass_kg > 0
    # A seam a twentieth of a millimetre wide is touching too; a fifth of a millimetre is a gap.
    seam = _write(tmp_path / "seam.obj", _box(0.02, (0.03005, 0.0, 0.0)))
    assert import_mesh(body, part_files={"handle": seam}, cache_dir=tmp_path, coacd_options=FAST_COACD).mass_kg > 0
    apart = _write(tmp_path / "apart_0.2mm.obj", _box(0.02, (0.0302, 0.0, 0.0)))
    with pytest.raises(ObjectError, match=r"are 0\.20 mm apart"):
        import_mesh(body, part_files={"handle": apart}, cache_dir=tmp_path)


def test_an_object_loaded_from_a_mesh_file_is_named_by_path_options_and_hash_and_loads_back(tmp_path):
    from graspopt.objects import load_reference, reference_json

    path = tmp_path / "peg.obj"
    path.write_bytes((FIXTURES / "peg.obj").read_bytes())
    obj = import_mesh(path, coacd_threshold=0.2, coacd_options=FAST_COACD, density_kg_m3=800.0)
    reference = reference_json(obj, str(path))
    assert reference["path"] == str(path.resolve()) and reference["id"] == obj.object_id
    assert reference["import"]["coacd_threshold"] == 0.2 and reference["import"]["density_kg_m3"] == 800.0
    again = load_reference(reference["id"], reference["path"], sha256=reference["sha256"],
                           options=reference["import"])
    assert again.object_id == obj.object_id and again.mass_kg == obj.mass_kg
    assert len(again.convex_pieces) == len(obj.convex_pieces)
    path.write_text(path.read_text() + "\n# edited\n")
    with pytest.raises(ObjectError, match=f"has changed since the grasps on object {obj.object_id} were made"):
        load_reference(reference["id"], reference["path"], sha256=reference["sha256"], options=reference["import"])
    assert reference_json(make_object("can", 0), "can-s0-d4bcc473") == {"id": "can-s0-d4bcc473"}


def _kept_faces_reference(faces: np.ndarray) -> list[int]:
    """Plain-Python statement of `solids._without_coincident_faces`: per vertex set, pair opposite
    windings off (walls between shells, both dropped) and keep one of the rest."""
    groups: dict[tuple, list[int]] = {}
    for index, face in enumerate(faces.tolist()):
        groups.setdefault(tuple(sorted(face)), []).append(index)
    dropped = set()
    for members in groups.values():
        a, b, c = faces[members[0]].tolist()
        same_winding = {(a, b, c), (b, c, a), (c, a, b)}
        forward = [m for m in members if tuple(faces[m].tolist()) in same_winding]
        backward = [m for m in members if m not in forward]
        pairs = min(len(forward), len(backward))
        dropped.update(forward[:pairs] + backward[:pairs])
        dropped.update((forward[pairs:] + backward[pairs:])[1:])
    return [i for i in range(len(faces)) if i not in dropped]


def test_coincident_faces_are_dropped_as_a_plain_reference_says():
    from graspopt.objects.solids import _without_coincident_faces

    rng = np.random.default_rng(0)
    sphere = trimesh.creation.icosphere(3).faces
    for _ in range(5):
        faces = sphere[rng.permutation(len(sphere))[:400]]
        repeated = faces[rng.integers(0, len(faces), 80)]
        repeated = np.array([np.roll(f, int(r))[:: 1 if keep else -1]  # any rotation, either winding
                             for f, r, keep in zip(repeated, rng.integers(0, 3, 80), rng.random(80) < 0.5)])
        faces = np.vstack([faces, repeated, repeated[:15]])[rng.permutation(len(faces) + 95)]
        kept = _without_coincident_faces(faces)
        assert kept.tolist() == _kept_faces_reference(faces)
        assert len(kept) < len(faces)  # the case has walls and duplicates


def test_the_edge_report_counts_what_keeps_a_mesh_open():
    from graspopt.objects.importer import _edge_report

    box = trimesh.creation.box([0.05, 0.05, 0.05])
    assert _edge_report(trimesh.Trimesh(box.vertices, box.faces[:-2], process=False)).startswith(
        "4 open boundary edges, 0 non-manifold edges")
    twin = trimesh.Trimesh(np.vstack([box.vertices, box.vertices + [0.05, 0, 0]]), np.vstack([box.faces, box.faces + 8]))
    assert _edge_report(twin).startswith("0 open boundary edges, 4 non-manifold edges")
