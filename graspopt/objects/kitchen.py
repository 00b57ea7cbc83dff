"""Kitchen categories: upright vessels and utensils (z up, standing on their base).

Each builder turns sampled parameters (metres) into labelled convex point sets; see `spec.py`.
"""

from __future__ import annotations

import numpy as np

from graspopt.objects.shapes import (
    ellipse_arc, frustum, revolved, shell_segments, tilt_up, tube)
from graspopt.objects.spec import CategorySpec

HALF_PI = 0.5 * np.pi
WALL_SEGMENTS = 16  # angular pieces of an open (concave) wall; sagitta at r = 8 cm is 1.5 mm
# Mug and cup walls have a body band and a rim band of this many pieces each (2N + base + handle
# <= 32 pieces): sagitta r (1 - cos(pi / N)) = 1.6 mm at the largest mug (r = 4.8 cm, N = 12) and
# 1.0 mm at the largest cup mouth (r = 4.5 cm, N = 15).
MUG_WALL_SEGMENTS = 12
CUP_WALL_SEGMENTS = 15
CERAMIC_DENSITY = 2000.0  # kg/m^3, of the real (hollow) mug and cup walls


def _hollow_wall(radius_at, wall_m, z_base, z_rim, z_top, segments):
    """An open-topped wall of thickness wall_m on a solid base: `body` below z_rim, `rim` above.

    radius_at(z) is the outer radius at height z; the inner face is wall_m further in. Both bands
    are `segments` angular shell pieces with the same edges as a `frustum(..., sides=segments)`
    base, so the cavity floor, the inner faces and the outer faces meet without steps. The body
    band is buried a little in the base below and the rim band above (see `shell_segments`).
    """
    def band(z0, z1, **bury):
        return shell_segments(radius_at(z0) - wall_m, radius_at(z0), z0,
                              radius_at(z1) - wall_m, radius_at(z1), z1, segments, **bury)

    return ([("body", points) for points in band(z_base, z_rim, bury_bottom=True, bury_top=True)]
            + [("rim", points) for points in band(z_rim, z_top)])


def _mug(p):
    r, height, wall = p["body_radius"], p["body_height"], p["wall_thickness"]
    z_base, z_rim = p["base_height"], height - p["rim_height"]
    pieces = [("base", frustum(r - p["base_inset"], 0.0, r, z_base, sides=MUG_WALL_SEGMENTS))]
    pieces += _hollow_wall(lambda z: r, wall, z_base, z_rim, height, MUG_WALL_SEGMENTS)
    thickness = p["handle_thickness"]
    span = min(p["handle_height"], z_rim - z_base - thickness)
    z_center = 0.5 * (z_base + z_rim)
    # The end capsules overlap the outer wall but stop 0.5 mm short of the inner face (at angle 0
    # the inner polygon has a vertex, radius r - wall), so nothing pokes into the cavity.
    x_attach = r - wall + 0.5 * thickness + 0.0005
    arc = ellipse_arc((x_attach, 0.0, z_center), r + p["handle_reach"] - x_attach, 0.5 * span,
                      -HALF_PI, HALF_PI, 7)
    return pieces + [("handle", points) for points in tube(arc, 0.5 * thickness)]


def _cup(p):
    r_bottom, r_top, height = p["bottom_radius"], p["top_radius"], p["height"]

    def radius_at(z):
        return r_bottom + (r_top - r_bottom) * z / height

    z_base, z_rim = p["base_height"], height - p["rim_height"]
    pieces = [("base", frustum(r_bottom - 0.002, 0.0, radius_at(z_base), z_base,
                               sides=CUP_WALL_SEGMENTS))]
    return pieces + _hollow_wall(radius_at, p["wall_thickness"], z_base, z_rim, height,
                                 CUP_WALL_SEGMENTS)


def _bottle(p):
    r, r_neck = p["body_radius"], p["neck_radius"]
    z_body = p["base_height"] + p["body_height"]
    z_shoulder = z_body + p["shoulder_height"]
    z_neck = z_shoulder + p["neck_height"]
    u = np.linspace(0.0, 1.0, 4)
    shoulder = [(r_neck + (r - r_neck) * np.cos(ui * HALF_PI), z_body + ui * p["shoulder_height"])
                for ui in u]
    r_cap = r_neck + p["cap_lip"]
    return ([("base", frustum(r - 0.003, 0.0, r, p["base_height"])),
             ("body", frustum(r, p["base_height"], r, z_body))]
            + [("shoulder", points) for points in revolved(shoulder)]
            + [("neck", frustum(r_neck, z_shoulder, r_neck, z_neck)),
               ("cap", frustum(r_cap, z_neck, r_cap, z_neck + p["cap_height"]))])


def _wine_glass(p):
    r_foot, r_stem, r_bowl = p["foot_radius"], p["stem_radius"], p["bowl_radius"]
    z_stem = p["foot_height"]
    z_bowl = z_stem + p["stem_height"]
    bowl_height = p["bowl_height"] - p["rim_height"]
    profile = []
    for u in (0.0, 0.15, 0.35, 0.6, 0.8, 1.0):
        r = 1.5 * r_stem + (r_bowl - 1.5 * r_stem) * np.sin(min(u / 0.8, 1.0) * HALF_PI)
        r -= 0.06 * r_bowl * max(0.0, u - 0.8) / 0.2  # the bowl closes in slightly at the top
        profile.append((r, z_bowl + u * bowl_height))
    r_top, z_top = profile[-1]
    return ([("base", frustum(r_foot, 0.0, max(2.5 * r_stem, 0.5 * r_foot), z_stem)),
             ("stem", frustum(r_stem, z_stem, r_stem, z_bowl, sides=12))]
            + [("bowl", points) for points in revolved(profile)]
            + [("rim", frustum(r_top, z_top, 0.985 * r_top, z_top + p["rim_height"]))])


def _open_vessel(p, sides=WALL_SEGMENTS):
    """Foot + solid floor + open wall (the cavity is real): shared by bowl and pan."""
    z_floor = p["foot_height"] + p["floor_height"]
    z_top = z_floor + p["wall_height"]
    r_floor, r_top, wall = p["floor_radius"], p["rim_radius"], p["wall_thickness"]
    pieces = [("base", frustum(p["foot_radius"] - 0.002, 0.0, p["foot_radius"], p["foot_height"],
                               sides=sides)),
              ("body", frustum(p["foot_radius"], p["foot_height"], r_floor, z_floor, sides=sides))]
    walls = shell_segments(r_floor - wall, r_floor, z_floor, r_top - wall, r_top, z_top, sides,
                           bury_bottom=True)
    return pieces + [("rim", points) for points in walls], z_floor, z_top


def _bowl(p):
    return _open_vessel(p)[0]


def _pan(p):
    pieces, z_floor, z_top = _open_vessel(p, sides=14)
    # The handle root sits in the wall at 60 % of its height, then tilts upward.
    z_root = z_floor + 0.6 * (z_top - z_floor)
    r_root = p["floor_radius"] + 0.6 * (p["rim_radius"] - p["floor_radius"]) - p["wall_thickness"]
    half_w, half_t = 0.5 * p["handle_width"], 0.5 * p["handle_thickness"]
    stick = frustum(0.8 * half_w, 0.0, half_w, p["handle_length"], axis="x",
                    b0_m=half_t, b1_m=half_t, sides=16)
    stick = tilt_up(stick, p["handle_angle_rad"]) + np.array([r_root, 0.0, z_root])
    return pieces + [("handle", stick)]


def _pot(p):
    r, height = p["body_radius"], p["body_height"]
    z_lid = height + p["lid_height"]
    lid_rim = r + p["lid_lip"]
    pieces = [("body", frustum(r - 0.003, 0.0, r, height)),
              ("lid", frustum(lid_rim, height, lid_rim, height + 0.004)),
              ("lid", frustum(r, height + 0.004, 0.45 * r, z_lid)),
              ("knob", frustum(0.7 * p["knob_radius"], z_lid, p["knob_radius"],
                               z_lid + p["knob_height"], sides=16))]
    thickness, half_w = p["handle_thickness"], 0.5 * p["handle_width"]
    z_handle = height - 0.015 - 0.5 * thickness
    for side in (1.0, -1.0):
        x_in, x_out = side * (r - thickness), side * (r + p["handle_reach"])
        loop = [(x_in, -half_w, z_handle), (x_out, -half_w, z_handle),
                (x_out, half_w, z_handle), (x_in, half_w, z_handle)]
        pieces += [("handle", points) for points in tube(loop, 0.5 * thickness)]
    return pieces


def _can(p):
    r, height = p["radius"], p["height"]
    chamfer_h, r_in = p["chamfer_height"], p["radius"] - p["chamfer_inset"]
    z_shoulder = height - p["rim_height"] - chamfer_h
    return [("base", frustum(r_in, 0.0, r, chamfer_h)),
            ("body", frustum(r, chamfer_h, r, z_shoulder)),
            ("lid", frustum(r, z_shoulder, r_in, height - p["rim_height"])),
            ("lid", frustum(r_in, height - p["rim_height"], r_in, height))]


def _teapot_radius(p, z):
    """Radius of the teapot body at height z: two half-ellipses meeting at the widest point."""
    r, height = p["body_radius"], p["body_height"]
    z_wide = 0.45 * height
    end_r = p["base_radius"] if z <= z_wide else p["opening_radius"]
    span = z_wide if z <= z_wide else height - z_wide
    semi = span / np.sqrt(1.0 - (end_r / r) ** 2)
    return r * np.sqrt(max(0.0, 1.0 - ((z - z_wide) / semi) ** 2))


def _teapot(p):
    height, r = p["body_height"], p["body_radius"]
    profile = [(_teapot_radius(p, u * height), u * height) for u in (0, .15, .3, .45, .62, .8, 1)]
    z_lid = height + p["lid_height"]
    r_open = p["opening_radius"]
    pieces = [("body", points) for points in revolved(profile)]
    pieces += [("lid", frustum(r_open + 0.002, height, 0.5 * r_open, z_lid)),
               ("knob", frustum(0.6 * p["knob_radius"], z_lid, p["knob_radius"],
                                z_lid + p["knob_height"], sides=16))]
    tip_r, length = p["spout_radius"], p["spout_length"]
    spout = [(0.6 * r, 0.0, 0.3 * height), (r + 0.35 * length, 0.0, 0.55 * height),
             (r + 0.8 * length, 0.0, height + 0.01)]
    pieces += [("spout", points) for points in tube(spout, [2.2 * tip_r, 1.5 * tip_r, tip_r])]
    thickness = p["handle_thickness"]
    z_low, z_high = 0.25 * height, 0.8 * height
    angles = np.linspace(-HALF_PI, HALF_PI, 6)
    handle = []
    for angle in angles:  # a C-shaped loop whose ends are buried in the body on the -x side
        z = 0.5 * (z_low + z_high) + 0.5 * (z_high - z_low) * np.sin(angle)
        x_attach = _teapot_radius(p, z) - thickness
        handle.append((-(x_attach + (p["handle_reach"] + thickness) * np.cos(angle)), 0.0, z))
    return pieces + [("handle", points) for points in tube(handle, 0.5 * thickness)]


def _ladle(p):
    r, depth = p["bowl_radius"], p["bowl_depth"]
    # Bowl: a solid spherical-cap-like dish with its flat top at z = 0.
    profile = [(r * np.sqrt(1.0 - (1.0 - u) ** 2) if u > 0 else 0.35 * r, -depth * (1.0 - u))
               for u in (0.0, 0.4, 0.75, 1.0)]
    pieces = [("bowl", points) for points in revolved(profile)]
    radius, length = p["handle_radius"], p["handle_length"]
    steep, shallow = p["handle_angle_rad"], 0.45 * p["handle_angle_rad"]
    p0 = np.array([0.8 * r, 0.0, -0.5 * radius])
    p1 = p0 + 0.3 * length * np.array([np.cos(steep), 0.0, np.sin(steep)])
    p2 = p1 + 0.4 * length * np.array([np.cos(shallow), 0.0, np.sin(shallow)])
    p3 = p2 + 0.3 * length * np.array([np.cos(shallow), 0.0, np.sin(shallow)])
    pieces += [("handle", points) for points in tube([p0, p1, p2], radius)]
    pieces += [("grip", points) for points in tube([p2, p3], [radius, 1.6 * radius])]
    return pieces


CATEGORIES = (
    CategorySpec("mug", "hollow ceramic mug (open cavity, `rim` is the top band of the wall) with a "
                 "D handle on +x; stands on its base", ("body", "rim", "base", "handle"), {
        "body_radius": (0.036, 0.048), "body_height": (0.08, 0.11), "rim_height": (0.008, 0.012),
        "wall_thickness": (0.004, 0.007), "base_height": (0.005, 0.008),
        "base_inset": (0.003, 0.006), "handle_height": (0.05, 0.075),
        "handle_reach": (0.022, 0.035), "handle_thickness": (0.010, 0.016)},
        CERAMIC_DENSITY, _mug, version=2),
    CategorySpec("cup", "hollow tapered ceramic tumbler without handle (open cavity, `rim` is the top band "
                 "of the wall); stands on its base", ("body", "rim", "base"), {
        "bottom_radius": (0.025, 0.033), "top_radius": (0.035, 0.045), "height": (0.08, 0.12),
        "rim_height": (0.008, 0.012), "wall_thickness": (0.004, 0.007),
        "base_height": (0.005, 0.008)}, CERAMIC_DENSITY, _cup, version=2),
    CategorySpec("bottle", "round bottle with cap; stands on its base",
                 ("body", "base", "shoulder", "neck", "cap"), {
        "body_radius": (0.028, 0.038), "body_height": (0.11, 0.16), "shoulder_height": (0.025, 0.045),
        "neck_radius": (0.011, 0.015), "neck_height": (0.015, 0.03), "cap_height": (0.012, 0.02),
        "cap_lip": (0.001, 0.002), "base_height": (0.006, 0.01)}, 650.0, _bottle),
    CategorySpec("wine_glass", "stemmed glass (solid bowl); stands on its foot", ("base", "stem", "bowl", "rim"), {
        "foot_radius": (0.03, 0.04), "foot_height": (0.004, 0.007), "stem_radius": (0.004, 0.006),
        "stem_height": (0.05, 0.09), "bowl_radius": (0.035, 0.045), "bowl_height": (0.07, 0.10),
        "rim_height": (0.005, 0.01)}, 700.0, _wine_glass),
    CategorySpec("bowl", "open bowl (real cavity, the rim is its thin wall); stands on its foot",
                 ("base", "body", "rim"), {
        "foot_radius": (0.03, 0.04), "foot_height": (0.006, 0.01), "floor_radius": (0.045, 0.058),
        "floor_height": (0.012, 0.02), "rim_radius": (0.065, 0.085), "wall_height": (0.025, 0.04),
        "wall_thickness": (0.004, 0.007)}, 900.0, _bowl, version=2),
    CategorySpec("pan", "open frying pan with a long handle on +x, tilted up", ("base", "body", "rim", "handle"), {
        "foot_radius": (0.055, 0.065), "foot_height": (0.003, 0.005), "floor_radius": (0.068, 0.078),
        "floor_height": (0.006, 0.01), "rim_radius": (0.08, 0.095), "wall_height": (0.025, 0.04),
        "wall_thickness": (0.003, 0.005), "handle_length": (0.11, 0.14),
        "handle_width": (0.022, 0.03), "handle_thickness": (0.012, 0.018),
        "handle_angle_rad": (0.05, 0.25)}, 1100.0, _pan, version=2),
    CategorySpec("pot", "cooking pot with lid and two loop handles on +-x", ("body", "lid", "knob", "handle"), {
        "body_radius": (0.055, 0.07), "body_height": (0.07, 0.10), "lid_lip": (0.002, 0.004),
        "lid_height": (0.008, 0.014), "knob_radius": (0.01, 0.015), "knob_height": (0.012, 0.02),
        "handle_reach": (0.02, 0.03), "handle_thickness": (0.01, 0.014),
        "handle_width": (0.04, 0.06)}, 380.0, _pot),
    CategorySpec("can", "drink or food can; stands on its base", ("body", "lid", "base"), {
        "radius": (0.026, 0.034), "height": (0.09, 0.125), "chamfer_height": (0.006, 0.01),
        "chamfer_inset": (0.003, 0.005), "rim_height": (0.002, 0.003)}, 900.0, _can),
    CategorySpec("teapot", "teapot, spout on +x, handle on -x; stands on its base",
                 ("body", "lid", "knob", "spout", "handle"), {
        "body_radius": (0.055, 0.068), "body_height": (0.08, 0.105), "base_radius": (0.035, 0.045),
        "opening_radius": (0.03, 0.038), "lid_height": (0.012, 0.02), "knob_radius": (0.008, 0.012),
        "knob_height": (0.01, 0.016), "spout_length": (0.05, 0.07), "spout_radius": (0.006, 0.009),
        "handle_reach": (0.025, 0.035), "handle_thickness": (0.01, 0.014)}, 550.0, _teapot),
    CategorySpec("ladle", "soup ladle, bowl down at -x, handle rising to +x", ("bowl", "handle", "grip"), {
        "bowl_radius": (0.035, 0.045), "bowl_depth": (0.025, 0.035), "handle_length": (0.18, 0.24),
        "handle_radius": (0.005, 0.008), "handle_angle_rad": (0.6, 0.9)}, 1100.0, _ladle),
)
