"""Point sets of convex primitives used to build library objects.

Every function returns the points of ONE convex solid (its convex hull is the primitive), or a list
of such point sets for curved shapes that are not convex (revolved profiles, bent tubes, segmented
shells). All lengths are metres; the frame is the builder's frame (z up), recentred later.
"""

from __future__ import annotations

import numpy as np

# Polygon resolution: enough that a 5 cm radius body deviates < 1 mm from a true circle
# (sagitta r * (1 - cos(pi / n)) = 0.43 mm for n = 24), small enough for fast collision queries.
DEFAULT_SIDES = 24
SPHERE_LATITUDES = 6
SPHERE_LONGITUDES = 12
# A shell segment reaches this fraction of a chord into its neighbour, that far under its surface.
SHELL_OVERLAP = 0.25
SHELL_INSET_M = 1e-6
SHELL_BURY_M = 2e-4  # depth of a shell's cap inside the solid below or above it


def circle(radius_m: float, s_m: float, *, axis: str = "z", sides: int = DEFAULT_SIDES,
           radius_b_m: float | None = None, center: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """An ellipse (circle if radius_b_m is None) perpendicular to `axis` at coordinate s_m.

    Returns:
        (sides, 3) points. For axis "z" the ellipse lies in the xy plane (semi-axes x, y); for
        axis "x" in the yz plane (semi-axes y, z); for axis "y" in the xz plane (semi-axes x, z).
        `center` is the in-plane offset, in the same (u, v) order.
    """
    b = radius_m if radius_b_m is None else radius_b_m
    angles = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    u = center[0] + radius_m * np.cos(angles)
    v = center[1] + b * np.sin(angles)
    s = np.full(sides, s_m)
    if axis == "z":
        return np.column_stack([u, v, s])
    if axis == "x":
        return np.column_stack([s, u, v])
    if axis == "y":
        return np.column_stack([u, s, v])
    raise ValueError(f"axis must be 'x', 'y' or 'z', got {axis!r}")


def frustum(r0_m: float, s0_m: float, r1_m: float, s1_m: float, *, axis: str = "z",
            sides: int = DEFAULT_SIDES, b0_m: float | None = None, b1_m: float | None = None,
            center: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """A (possibly elliptic) truncated cone between coordinates s0_m and s1_m along `axis`."""
    return np.vstack([
        circle(r0_m, s0_m, axis=axis, sides=sides, radius_b_m=b0_m, center=center),
        circle(r1_m, s1_m, axis=axis, sides=sides, radius_b_m=b1_m, center=center),
    ])


def revolved(profile_rs: list[tuple[float, float]], *, axis: str = "z",
             sides: int = DEFAULT_SIDES) -> list[np.ndarray]:
    """A solid of revolution from an (radius, axial coordinate) polyline, one frustum per segment.

    Consecutive frusta share a face, so their union is exactly the revolved polygonal solid.
    """
    return [frustum(r0, s0, r1, s1, axis=axis, sides=sides)
            for (r0, s0), (r1, s1) in zip(profile_rs[:-1], profile_rs[1:])]


def box(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> np.ndarray:
    """The 8 corners of an axis-aligned box between corners lo and hi (metres)."""
    lo_arr, hi_arr = np.asarray(lo, float), np.asarray(hi, float)
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
    return lo_arr + corners * (hi_arr - lo_arr)


def centered_box(center: tuple[float, float, float], size: tuple[float, float, float]) -> np.ndarray:
    """An axis-aligned box given its centre and full side lengths (metres)."""
    c, half = np.asarray(center, float), 0.5 * np.asarray(size, float)
    return box(tuple(c - half), tuple(c + half))


def sphere(center, radius_m: float) -> np.ndarray:
    """A UV sphere polyhedron (poles included) of the given radius."""
    lat = np.linspace(0.0, np.pi, SPHERE_LATITUDES + 1)[1:-1]
    lon = np.linspace(0.0, 2.0 * np.pi, SPHERE_LONGITUDES, endpoint=False)
    lat_grid, lon_grid = np.meshgrid(lat, lon, indexing="ij")
    ring = np.column_stack([
        (np.sin(lat_grid) * np.cos(lon_grid)).ravel(),
        (np.sin(lat_grid) * np.sin(lon_grid)).ravel(),
        np.cos(lat_grid).ravel(),
    ])
    unit = np.vstack([[0.0, 0.0, 1.0], ring, [0.0, 0.0, -1.0]])
    return np.asarray(center, float) + radius_m * unit


def capsule(p0, p1, radius0_m: float, radius1_m: float | None = None) -> np.ndarray:
    """The convex hull of two spheres (a capsule, or a cone-capsule if the radii differ)."""
    r1 = radius0_m if radius1_m is None else radius1_m
    return np.vstack([sphere(p0, radius0_m), sphere(p1, r1)])


def tube(polyline, radius_m: float | list[float]) -> list[np.ndarray]:
    """A bent tube along a polyline as a chain of capsules (one convex piece per segment).

    Args:
        polyline: (K, 3) centreline points.
        radius_m: one radius, or K radii (a tapered tube).
    """
    points = np.asarray(polyline, float)
    radii = np.broadcast_to(np.asarray(radius_m, float), (len(points),))
    return [capsule(points[i], points[i + 1], radii[i], radii[i + 1]) for i in range(len(points) - 1)]


def shell_segments(inner_r0_m: float, outer_r0_m: float, z0_m: float, inner_r1_m: float,
                   outer_r1_m: float, z1_m: float, segments: int, *, bury_bottom: bool = False,
                   bury_top: bool = False) -> list[np.ndarray]:
    """An open-topped conical wall split into `segments` angular pieces, each exactly convex.

    In every horizontal slice a piece is a trapezoid (outer chord, inner chord, two radial edges)
    plus a wedge reaching into the next piece, so the union of the pieces is the polygonal shell
    itself, with the cavity left empty. Edge k sits at angle 2 pi k / segments.

    manifold3d keeps a zero-width crack (internal faces) between solids that merely share a face,
    so neighbours overlap (the wedge), and `bury_bottom` / `bury_top` add a thin tapered cap,
    SHELL_BURY_M deep, that sinks into the solid the wall stands on / the band stacked on top
    (which must reach at least half the wall thickness out from the inner face there).
    """
    angles = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    # Index segments + 1 wraps to edge 1; the closing edge is exactly edge 0 (cos 2 pi != 1.0).
    unit = np.column_stack([np.cos(angles), np.sin(angles)])
    unit = np.vstack([unit, unit[:2]])
    rings = [(inner_r0_m, outer_r0_m, z0_m), (inner_r1_m, outer_r1_m, z1_m)]
    if bury_bottom:
        wall = outer_r0_m - inner_r0_m
        rings.append((inner_r0_m + 0.25 * wall, outer_r0_m - 0.5 * wall, z0_m - SHELL_BURY_M))
    if bury_top:
        wall = outer_r1_m - inner_r1_m
        rings.append((inner_r1_m + 0.25 * wall, outer_r1_m - 0.5 * wall, z1_m + SHELL_BURY_M))
    pieces = []
    for i in range(segments):
        u0, u1, u2 = unit[i], unit[i + 1], unit[i + 2]
        points = []
        for r_in, r_out, z in rings:
            # The wedge runs along this piece's own inner chord, which continues inside the next
            # piece's wall, and just under the next piece's outer chord.
            inner_end = r_in * u1 + SHELL_OVERLAP * r_in * (u1 - u0)
            outer_end = (r_out - SHELL_INSET_M) * (u1 + SHELL_OVERLAP * (u2 - u1))
            flat = np.array([r_in * u0, r_out * u0, r_in * u1, r_out * u1, inner_end, outer_end])
            points.append(np.column_stack([flat, np.full(len(flat), z)]))
        pieces.append(np.vstack(points))
    return pieces


def ellipse_arc(center, semi_u_m: float, semi_v_m: float, angle0_rad: float, angle1_rad: float,
                count: int, *, plane: str = "xz") -> np.ndarray:
    """Points on an elliptic arc, for handle centrelines.

    Returns:
        (count, 3) points center + (semi_u cos a) e_u + (semi_v sin a) e_v, with (e_u, e_v) the
        first and second axes of `plane` ("xz" or "xy").
    """
    angles = np.linspace(angle0_rad, angle1_rad, count)
    u, v = semi_u_m * np.cos(angles), semi_v_m * np.sin(angles)
    zeros = np.zeros(count)
    offsets = {"xz": np.column_stack([u, zeros, v]), "xy": np.column_stack([u, v, zeros])}[plane]
    return np.asarray(center, float) + offsets


def mirror_x(points: np.ndarray) -> np.ndarray:
    """Mirror a point set through the yz plane (x -> -x)."""
    return points * np.array([-1.0, 1.0, 1.0])


def tilt_up(points: np.ndarray, angle_rad: float, pivot=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Rotate about the y axis through `pivot` so that +x turns towards +z by angle_rad."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    rotation = np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])
    pivot_arr = np.asarray(pivot, float)
    return (np.asarray(points, float) - pivot_arr) @ rotation.T + pivot_arr
