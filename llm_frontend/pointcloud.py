"""Object point clouds for the language front end: sampled from a mesh or read from a file.

Frames and units: points are in metres in the object frame O. For library objects and imported
meshes O is the object's own frame (origin at the bounding-box centre, z up). A raw point cloud
in some frame S gets O = S translated to the cloud's bounding-box centre; `ObjectCloud.origin_S`
keeps that offset so grasps can be reported back in S. The model sees ``points_O / radius_m``
(the unit sphere) and the radius as a scale token.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspopt.objects.importer import EXTENT_LIMITS_M

CLOUD_SUFFIXES = (".npy", ".xyz", ".txt", ".pts", ".csv", ".pcd")
MIN_POINTS = 32


class CloudError(ValueError):
    """A point cloud that cannot be used; the message says what to fix."""


@dataclass(frozen=True)
class ObjectCloud:
    """``points_O`` (N, 3) metres in O; ``radius_m`` = max |p|; ``origin_S`` = O's origin in the source frame."""

    points_O: np.ndarray
    radius_m: float
    origin_S: np.ndarray

    @property
    def normalised(self) -> np.ndarray:
        """Points on the unit sphere scale, float32 (N, 3): what the encoder reads."""
        return (self.points_O / self.radius_m).astype(np.float32)

    @property
    def frame(self):
        """The `codec.CloudFrame` of `normalised`: ``p_N = (p_S - origin_S) / radius_m``."""
        from llm_frontend.codec import CloudFrame

        return CloudFrame(self.origin_S, self.radius_m)


def check_points(points: np.ndarray, what: str = "point cloud", scale: float | None = None) -> np.ndarray:
    """Validated (N, 3) float64 points in metres.

    Raises:
        CloudError: wrong shape, fewer than MIN_POINTS points, NaN/inf, all points (nearly) equal,
            or an extent outside the plausible object range (a hint says to pass a scale when the
            numbers look like millimetres).
    """
    points = np.asarray(points, dtype=float)
    if points.size == 0:
        raise CloudError(f"{what} is empty")
    if points.ndim != 2 or points.shape[1] < 3:
        raise CloudError(f"{what}: expected an (N, 3) array of x, y, z, got shape {points.shape}")
    if points.shape[0] in (3, 6) and points.shape[1] > max(points.shape[0], MIN_POINTS - 1):
        raise CloudError(f"{what}: got shape {points.shape}, which looks transposed (one row per coordinate); "
                         "a cloud is one row per point, (N, 3): transpose it (points.T)")
    points = points[:, :3]
    if points.shape[0] == 0:
        raise CloudError(f"{what} is empty")
    if not np.all(np.isfinite(points)):
        bad = int((~np.isfinite(points)).any(axis=1).sum())
        raise CloudError(f"{what}: {bad} of {len(points)} points contain NaN or infinity; remove them")
    if points.shape[0] < MIN_POINTS:
        raise CloudError(f"{what} has {len(points)} points; at least {MIN_POINTS} are needed")
    if scale is not None:
        if not (np.isfinite(scale) and scale > 0):
            raise CloudError(f"scale must be a positive number, got {scale!r}")
        points = points * scale
    extent = float(np.max(points.max(axis=0) - points.min(axis=0)))
    lo, hi = EXTENT_LIMITS_M
    if extent < 1e-6:
        raise CloudError(f"{what}: all points coincide (extent {extent:.3g} m)")
    if not lo <= extent <= hi:
        hint = "if it is in millimetres pass --scale 0.001" if extent > hi else "pass --scale S to convert it to metres"
        raise CloudError(f"{what}: extent {extent:.4g} (units?) is outside {lo}-{hi} m; {hint}")
    return points


def resample_indices(count: int, num_points: int, seed: int) -> np.ndarray:
    """Indices of exactly ``num_points`` of ``count`` rows: a seeded subset, or every row plus
    seeded repeats if fewer."""
    rng = np.random.default_rng(seed)
    if count >= num_points:
        return np.sort(rng.choice(count, num_points, replace=False))
    return np.concatenate([np.arange(count), rng.choice(count, num_points - count, replace=True)])


def resample(points: np.ndarray, num_points: int, seed: int) -> np.ndarray:
    """Exactly ``num_points`` rows: a seeded subset, or all rows plus seeded repeats if fewer."""
    return points[resample_indices(len(points), num_points, seed)]


def cloud_from_points(points_S: np.ndarray, num_points: int, seed: int = 0, scale: float | None = None,
                      what: str = "point cloud") -> ObjectCloud:
    """An `ObjectCloud` from raw points in a source frame S (centred on their bounding box)."""
    points_S = check_points(points_S, what, scale)
    origin = 0.5 * (points_S.min(axis=0) + points_S.max(axis=0))
    points_O = resample(points_S - origin, num_points, seed)
    return ObjectCloud(points_O, float(np.linalg.norm(points_O, axis=1).max()), origin)


def cloud_from_object(obj, num_points: int, seed: int = 0) -> ObjectCloud:
    """Area-uniform surface samples of an `ObjectInstance` (already in its frame O)."""
    from graspopt.objects import sample_surface

    points_O = sample_surface(obj, num_points, seed).points_O
    return ObjectCloud(points_O, float(np.linalg.norm(points_O, axis=1).max()), np.zeros(3))


def partial_view_cloud(obj, num_points: int, seed: int, camera=None) -> ObjectCloud:
    """The single-view partial cloud of ``obj`` seen from the viewpoint of ``seed``, resampled to
    ``num_points`` and centred on its own bounding box (``origin_S`` = that centre in O, metres).
    The simulated depth camera is `views.DepthCamera` (``camera`` None: its defaults; `views`).

    Raises:
        CloudError: the camera saw fewer than MIN_POINTS points (raise ``camera.resolution``).
    """
    from llm_frontend.views import DepthCamera, depth_view

    view = depth_view(obj, seed, camera or DepthCamera())
    return cloud_from_view(view.points_O, num_points, seed)


def cloud_from_view(points_O: np.ndarray, num_points: int, seed: int) -> ObjectCloud:
    """An `ObjectCloud` of visible points (metres in O), centred on their bounding box."""
    if len(points_O) < MIN_POINTS:
        raise CloudError(f"the depth camera saw {len(points_O)} points; at least {MIN_POINTS} are needed "
                         "(raise DepthCamera.resolution)")
    origin = 0.5 * (points_O.min(axis=0) + points_O.max(axis=0))
    centred = resample(points_O - origin, num_points, seed)
    return ObjectCloud(centred, float(np.linalg.norm(centred, axis=1).max()), origin)


def read_points(path: str | Path) -> np.ndarray:
    """Points from ``.npy`` (N, >=3), whitespace/comma text (``.xyz``, ``.txt``, ``.pts``, ``.csv``)
    or ASCII ``.pcd``; a ``.ply`` holding only vertices is read too.

    Raises:
        CloudError: missing file, unknown suffix, or unreadable contents.
    """
    path = Path(path)
    if not path.is_file():
        raise CloudError(f"point cloud file not found: {path}")
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            return np.load(path, allow_pickle=False)
        if suffix == ".pcd":  # the header is ASCII even when the payload is binary
            lines = path.read_bytes().decode("latin-1").splitlines()
            start = next((i for i, l in enumerate(lines) if l.strip().upper().startswith("DATA")), None)
            if start is None:
                raise CloudError(f"{path}: not a .pcd file (no DATA line in its header)")
            if "ascii" not in lines[start].lower():
                raise CloudError(f"{path}: only ASCII .pcd files are supported (DATA ascii); this one is "
                                 f"'{lines[start].strip()[:40]}'")
            return np.loadtxt(lines[start + 1:], ndmin=2)
        if suffix == ".ply":
            import trimesh

            loaded = trimesh.load(path, process=False)
            return np.asarray(loaded.vertices)
        if suffix in CLOUD_SUFFIXES:
            text = path.read_text().replace(",", " ")
            if not text.strip():
                raise CloudError(f"point cloud {path} is empty")
            return np.loadtxt(text.splitlines(), ndmin=2)
    except CloudError:
        raise
    except Exception as error:  # numpy / trimesh parse errors: say which file and why
        raise CloudError(f"could not read points from {path}: {error}") from None
    raise CloudError(f"{path}: unknown point cloud format '{suffix}'; use one of {', '.join(CLOUD_SUFFIXES)} or .ply")
