"""Single-view partial point clouds: a simulated depth camera ray-casts an object's mesh.

The real-world setting of the seed paper: one camera sees one side of the object. A pinhole
camera at a seeded random viewpoint (azimuth uniform, elevation in `DepthCamera.elevation_deg`,
looking at O's origin from ``distance_radii`` bounding radii away, image plane fitted to the
object's projection) casts ``resolution x resolution`` rays; the first hit of each is a depth pixel
(optionally with Gaussian depth noise along the ray). The visible points are resampled to N and
centred on their own bounding box, as a raw cloud from a sensor would be, by
`pointcloud.partial_view_cloud`: the returned `ObjectCloud`'s ``origin_S`` is that centre in O,
so grasps decoded on it come back in O. Ray casting is plain numpy (`first_hits`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np



@dataclass(frozen=True)
class DepthCamera:
    """The simulated sensor. Angles in degrees; ``distance_radii`` in object bounding radii;
    ``noise_m`` the standard deviation of the depth noise (metres, along each ray)."""

    resolution: int = 64
    elevation_deg: tuple[float, float] = (-10.0, 70.0)
    distance_radii: float = 3.0
    noise_m: float = 0.0

    def __post_init__(self):
        low, high = self.elevation_deg
        if self.resolution < 8 or not -90.0 <= low <= high <= 90.0 or self.distance_radii <= 1.0 or self.noise_m < 0:
            raise ValueError(f"invalid DepthCamera {self}: resolution >= 8, -90 <= elevation low <= high <= 90, "
                             "distance_radii > 1 and noise_m >= 0")


@dataclass(frozen=True)
class DepthView:
    """What one camera saw: ``points_O`` (M, 3) metres in O, the mesh ``face_index`` (M,) each
    point lies on, and the camera position ``eye_O`` (3,)."""

    points_O: np.ndarray
    face_index: np.ndarray
    eye_O: np.ndarray


def camera_basis(eye_O: np.ndarray) -> np.ndarray:
    """(3, 3) rows right, up, forward of a camera at ``eye_O`` looking at O's origin."""
    forward = -eye_O / np.linalg.norm(eye_O)
    helper = np.array([0.0, 0.0, 1.0]) if abs(forward[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    right = np.cross(forward, helper)
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(right, forward), forward])


def camera_rays(eye_O: np.ndarray, vertices_O: np.ndarray, resolution: int) -> np.ndarray:
    """(R*R, 3) unit ray directions of a pinhole camera at ``eye_O`` looking at O's origin, its
    image plane fitted (with 2 % margin) to the projection of ``vertices_O``."""
    basis = camera_basis(eye_O)
    local = (vertices_O - eye_O) @ basis.T  # (V, 3): right, up, depth
    tangent = local[:, :2] / local[:, 2:3]
    low, high = tangent.min(axis=0), tangent.max(axis=0)
    pad = 0.02 * (high - low)
    gx, gy = np.meshgrid(np.linspace(low[0] - pad[0], high[0] + pad[0], resolution),
                         np.linspace(low[1] - pad[1], high[1] + pad[1], resolution))
    directions = basis[2] + gx.reshape(-1, 1) * basis[0] + gy.reshape(-1, 1) * basis[1]
    return directions / np.linalg.norm(directions, axis=1, keepdims=True)


def depth_view(obj, seed: int, camera: DepthCamera = DepthCamera()) -> DepthView:
    """Ray-cast ``obj`` (an `ObjectInstance`) from a viewpoint drawn from ``default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    mesh = obj.mesh
    radius = float(np.linalg.norm(mesh.vertices, axis=1).max())
    azimuth = rng.uniform(0.0, 2.0 * np.pi)
    elevation = np.radians(rng.uniform(*camera.elevation_deg))
    distance = camera.distance_radii * radius
    eye = distance * np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                               np.sin(elevation)])
    directions = camera_rays(eye, np.asarray(mesh.vertices), camera.resolution)
    triangles = np.asarray(mesh.vertices, float)[np.asarray(mesh.faces)]
    # The mesh is closed with outward normals, so a first hit is always on a face turned to the eye.
    front = np.flatnonzero(np.einsum("fi,fi->f", np.asarray(mesh.face_normals), triangles[:, 0] - eye) < 0)
    depth, hit = first_hits(eye, directions, triangles[front])
    face_index = np.where(hit >= 0, front[np.maximum(hit, 0)], -1)
    seen = np.isfinite(depth)
    depth, face_index, directions = depth[seen], face_index[seen], directions[seen]
    if camera.noise_m > 0 and len(depth):
        depth = depth + rng.normal(0.0, camera.noise_m, len(depth))
    return DepthView(eye + depth[:, None] * directions, face_index, eye)


def first_hits(eye_O: np.ndarray, directions: np.ndarray, triangles: np.ndarray,
               chunk: int = 1024) -> tuple[np.ndarray, np.ndarray]:
    """Möller-Trumbore ray casting of rays ``eye_O + t d`` against ``triangles`` (F, 3, 3).

    Returns:
        (R,) distance t of each ray's first hit (inf for a miss) and (R,) the face hit (-1 for a miss).
    """
    a = triangles[:, 0]
    e1, e2 = triangles[:, 1] - a, triangles[:, 2] - a  # (F, 3)
    s = eye_O - a  # (F, 3)
    q = np.cross(s, e1)  # (F, 3)
    t_num = np.einsum("fi,fi->f", e2, q)  # (F,)
    depth = np.full(len(directions), np.inf)
    face = np.full(len(directions), -1, dtype=np.int64)
    for start in range(0, len(directions), chunk):
        d = directions[start:start + chunk]  # (C, 3)
        p = np.cross(d[:, None, :], e2[None])  # (C, F, 3)
        det = np.einsum("cfi,fi->cf", p, e1)
        with np.errstate(divide="ignore", invalid="ignore"):
            inverse = 1.0 / det
            u = np.einsum("cfi,fi->cf", p, s) * inverse
            v = (d @ q.T) * inverse
            t = t_num[None] * inverse
        valid = (np.abs(det) > 1e-12) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
        t = np.where(valid, t, np.inf)
        best = t.argmin(axis=1)
        rows = np.arange(len(d))
        depth[start:start + chunk] = t[rows, best]
        face[start:start + chunk] = np.where(np.isfinite(t[rows, best]), best, -1)
    return depth, face
