"""Our unseen benchmark set: deterministic, closed solids, labels carried over, the odd objects the issue asks for."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

import unseen_set  # noqa: E402


@pytest.fixture(scope="module")
def sources():
    return unseen_set.build_sources(0)


def test_the_same_seed_builds_the_same_meshes(sources):
    again = unseen_set.build_sources(0)
    assert [s.name for s in sources] == [s.name for s in again]
    for one, two in zip(sources, again):
        for part in one.parts:
            np.testing.assert_array_equal(one.parts[part][0], two.parts[part][0])


def test_every_part_file_is_a_closed_volume_and_every_face_has_a_label(sources):
    for source in sources:
        for part, (vertices, faces) in source.parts.items():
            assert trimesh.Trimesh(vertices, faces).is_volume, (source.name, part)
        if source.face_labels is not None:
            assert len(source.face_labels) == len(source.parts["mesh"][1])


def test_subdivision_keeps_each_face_label_on_its_four_children():
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    labels = tuple("top" if c[2] > 0.049 else "rest" for c in box.triangles_center)
    vertices, faces, new_labels = unseen_set._subdivide(np.array(box.vertices), np.array(box.faces), labels)
    assert len(faces) == 4 * len(box.faces)
    top = trimesh.Trimesh(vertices, faces).triangles_center[np.array(new_labels) == "top"]
    assert len(top) == 4 * labels.count("top") and np.allclose(top[:, 2], 0.05)


def test_the_set_has_a_thin_plate_a_heavy_object_and_objects_of_several_solids(sources):
    by_name = {s.name: s for s in sources}
    plate_vertices = by_name["plate_with_knob"].parts["plate"][0]
    assert np.ptp(plate_vertices, axis=0).min() <= 0.01
    block = by_name["heavy_block"]
    volume = trimesh.Trimesh(*block.parts["body"]).volume
    assert block.density_kg_m3 * volume == pytest.approx(1.5, rel=1e-6)
    assert len(by_name["dumbbell"].parts) == 3 and len(by_name["cup_with_handle"].parts) == 2
