"""Reading a user's point cloud: every bad file is a CloudError that says what is wrong."""

import re

import numpy as np
import pytest

from llm_frontend.pointcloud import CloudError, check_points, read_points


def _cloud(n: int = 200, size_m: float = 0.08) -> np.ndarray:
    return np.random.default_rng(0).uniform(-size_m / 2, size_m / 2, size=(n, 3))


@pytest.mark.parametrize("name, text, message", [
    ("empty.txt", "", "is empty"),
    ("blank.xyz", "\n  \n", "is empty"),
    ("garbage.pcd", "hello\nworld\n", "not a .pcd file (no DATA line"),
    ("binary.pcd", "VERSION .7\nFIELDS x y z\nDATA binary\n", "only ASCII .pcd files are supported (DATA ascii)"),
    ("words.txt", "a b c\nd e f\n", "could not read points from"),
    ("cloud.las", "1 2 3\n", "unknown point cloud format '.las'"),
])
def test_a_file_that_holds_no_usable_points_is_refused_with_the_reason(tmp_path, name, text, message):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(CloudError, match=re.escape(message)):
        check_points(read_points(path))


def test_a_binary_pcd_is_named_as_binary_not_as_undecodable(tmp_path):
    path = tmp_path / "scan.pcd"
    header = "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nPOINTS 2\nDATA binary\n"
    path.write_bytes(header.encode() + np.array([[0.5, -1.0, 2.0], [3.0, 1e-3, -7.0]], "<f4").tobytes())
    with pytest.raises(CloudError, match=re.escape("only ASCII .pcd files are supported (DATA ascii)")):
        read_points(path)


def test_an_empty_array_is_empty_whatever_its_shape():
    for empty in (np.zeros((0, 3)), np.zeros((0,)), np.zeros((0, 1))):
        with pytest.raises(CloudError, match="is empty"):
            check_points(empty)


@pytest.mark.parametrize("points, message", [
    (np.zeros((10, 2)), r"expected an \(N, 3\) array"),
    (np.vstack([_cloud(), [[np.nan, 0, 0]]]), "1 of 201 points contain NaN"),
    (_cloud() * 1000.0, "millimetres"),
    (_cloud().T, r"shape \(3, 200\), which looks transposed"),
])
def test_wrong_shape_nan_and_millimetres_are_named(points, message):
    with pytest.raises(CloudError, match=message):
        check_points(points)


def test_a_text_cloud_with_commas_reads_like_one_with_spaces(tmp_path):
    cloud = _cloud()
    (tmp_path / "c.txt").write_text("\n".join(",".join(f"{v:.6f}" for v in row) for row in cloud))
    (tmp_path / "s.xyz").write_text("\n".join(" ".join(f"{v:.6f}" for v in row) for row in cloud))
    np.testing.assert_allclose(read_points(tmp_path / "c.txt"), read_points(tmp_path / "s.xyz"))
    assert check_points(read_points(tmp_path / "c.txt")).shape == (200, 3)
