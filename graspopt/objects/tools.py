"""Tool and household categories. Long tools lie flat on a table: long axis along +x, z up.

Each builder turns sampled parameters (metres) into labelled convex point sets; see `spec.py`.
"""

from __future__ import annotations

import numpy as np

from graspopt.objects.shapes import box, centered_box, frustum
from graspopt.objects.spec import CategorySpec


def _stick(x0, x1, width0, thickness0, width1, thickness1, sides=16):
    """An elliptic frustum along x with full width (y) and thickness (z) at each end."""
    return frustum(0.5 * width0, x0, 0.5 * width1, x1, axis="x", sides=sides,
                   b0_m=0.5 * thickness0, b1_m=0.5 * thickness1)


def _hammer(p):
    length, width, thickness = p["handle_length"], p["handle_width"], p["handle_thickness"]
    size = p["head_size"]
    x_grip = 0.45 * length
    head_half = 0.5 * (p["head_length"] - p["face_length"] - p["claw_length"])
    face_r = 0.55 * size
    return [
        ("grip", _stick(0.0, x_grip, 0.95 * width, 0.95 * thickness, width, thickness)),
        ("handle", _stick(x_grip, length, width, thickness, 0.75 * width, 0.75 * thickness)),
        ("head", box((length - 0.5 * size, -head_half, -0.5 * size),
                     (length + 0.5 * size, head_half, 0.5 * size))),
        ("face", frustum(0.9 * face_r, head_half - 0.002, face_r, head_half + p["face_length"],
                         axis="y", center=(length, 0.0))),
        # The claw tapers to a thin edge in z away from the head.
        ("claw", np.vstack([
            box((length - 0.5 * size, -head_half, -0.5 * size),
                (length + 0.5 * size, -head_half + 0.002, 0.5 * size)),
            box((length - 0.4 * size, -head_half - p["claw_length"], -0.15 * size),
                (length + 0.4 * size, -head_half - p["claw_length"] + 0.001, 0.15 * size))])),
    ]


def _screwdriver(p):
    length, r = p["handle_length"], p["handle_radius"]
    profile = [(0.75 * r, 0.0), (r, 0.12 * length), (r, 0.75 * length), (0.6 * r, length)]
    x_tip = length + p["shaft_length"]
    shaft_r = p["shaft_radius"]
    blade = box((x_tip + p["tip_length"] - 0.001, -1.05 * shaft_r, -0.0004),
                (x_tip + p["tip_length"], 1.05 * shaft_r, 0.0004))
    return ([("handle", frustum(r0, s0, r1, s1, axis="x"))
             for (r0, s0), (r1, s1) in zip(profile[:-1], profile[1:])]
            + [("shaft", frustum(shaft_r, length, shaft_r, x_tip, axis="x", sides=12)),
               ("tip", np.vstack([frustum(shaft_r, x_tip, shaft_r, x_tip + 0.001, axis="x",
                                          sides=12), blade]))])


def _knife(p):
    length, width, thickness = p["handle_length"], p["handle_width"], p["handle_thickness"]
    x_blade = length + p["bolster_length"] - 0.002
    blade_l, blade_h, blade_t = p["blade_length"], p["blade_height"], p["blade_thickness"]
    y_spine = 0.5 * width - 0.002
    # Blade outline in the xy plane (a convex pentagon); thick at the spine, thin at the edge.
    outline = [(x_blade, y_spine, 0.5), (x_blade + 0.8 * blade_l, y_spine, 0.5),
               (x_blade + blade_l, y_spine - 0.6 * blade_h, 1 / 6),
               (x_blade + 0.85 * blade_l, y_spine - blade_h, 1 / 6),
               (x_blade, y_spine - blade_h, 1 / 6)]
    blade = np.array([(x, y, sign * fraction * blade_t) for x, y, fraction in outline
                      for sign in (1.0, -1.0)])
    return [("handle", _stick(0.0, length, 0.9 * width, 0.9 * thickness, width, thickness)),
            ("bolster", box((length - 0.004, -0.5 * width, -0.4 * thickness),
                            (length + p["bolster_length"], 0.5 * width, 0.4 * thickness))),
            ("blade", blade)]


def _spatula(p):
    length = p["handle_length"]
    x_neck_end = length + p["neck_length"]
    head_w, head_t = p["head_width"], p["head_thickness"]
    x_head_end = x_neck_end + p["head_length"]
    head = np.vstack([
        centered_box((x_neck_end - 0.0015, 0.0, 0.0), (0.003, 0.6 * head_w, head_t)),
        centered_box((x_head_end - 0.0005, 0.0, 0.0), (0.001, head_w, head_t))])
    return [("handle", _stick(0.0, length, 0.9 * p["handle_width"], 0.9 * p["handle_thickness"],
                              p["handle_width"], p["handle_thickness"])),
            ("neck", box((length - 0.005, -0.5 * p["neck_width"], -0.5 * p["neck_thickness"]),
                         (x_neck_end, 0.5 * p["neck_width"], 0.5 * p["neck_thickness"]))),
            ("head", head)]


def _toothbrush(p):
    length, width, thickness = p["handle_length"], p["handle_width"], p["handle_thickness"]
    neck_w = p["neck_width"]
    x_head = length + p["neck_length"]
    head_l, head_w, head_t = p["head_length"], p["head_width"], p["head_thickness"]
    handle = [_stick(0.0, 0.15 * length, 0.9 * width, 0.9 * thickness, width, thickness),
              _stick(0.15 * length, 0.8 * length, width, thickness, width, thickness),
              _stick(0.8 * length, length, width, thickness, 0.7 * width, 0.7 * thickness)]
    return ([("handle", points) for points in handle]
            + [("neck", _stick(length - 0.002, x_head, neck_w, 0.8 * neck_w,
                               0.85 * neck_w, 0.7 * neck_w, sides=12)),
               ("head", box((x_head - 0.002, -0.5 * head_w, -0.5 * head_t),
                            (x_head + head_l, 0.5 * head_w, 0.5 * head_t))),
               ("bristles", box((x_head + 0.075 * head_l, -0.4 * head_w, 0.5 * head_t),
                                (x_head + 0.925 * head_l, 0.4 * head_w,
                                 0.5 * head_t + p["bristle_height"])))])


def _flashlight(p):
    r, r_head = p["body_radius"], p["head_radius"]
    x_body = p["tail_length"]
    x_head = x_body + p["body_length"]
    x_end = x_head + p["head_length"]
    x_switch = x_body + 0.7 * p["body_length"]
    return [("tail", frustum(0.9 * r, 0.0, r, x_body, axis="x")),
            ("body", frustum(r, x_body, r, x_head, axis="x")),
            ("head", frustum(r, x_head, r_head, x_head + 0.6 * p["head_length"], axis="x")),
            ("head", frustum(r_head, x_head + 0.6 * p["head_length"], r_head, x_end, axis="x")),
            ("lens", frustum(0.85 * r_head, x_end, 0.85 * r_head, x_end + 0.002, axis="x")),
            ("switch", box((x_switch - 0.007, -0.005, r - 0.002),
                           (x_switch + 0.007, 0.005, r + p["switch_height"])))]


def _spray_bottle(p):
    half_w, half_d, r_neck = 0.5 * p["body_width"], 0.5 * p["body_depth"], p["neck_radius"]
    z_shoulder = p["body_height"]
    z_neck = z_shoulder + p["shoulder_height"]
    z_head = z_neck + p["neck_height"]
    x_back = -r_neck - 0.004
    x_front = x_back + p["head_length"]
    z_nozzle = z_head + 0.65 * p["head_height"]
    trigger_x = x_front - 0.01 - p["trigger_thickness"]
    half_tw = 0.5 * p["trigger_width"]
    trigger = np.vstack([  # leans forward (+x) towards its lower end
        box((trigger_x, -half_tw, z_head - 0.004),
            (trigger_x + p["trigger_thickness"], half_tw, z_head + 0.002)),
        box((trigger_x + 0.006, -half_tw, z_head - p["trigger_length"]),
            (trigger_x + 0.006 + p["trigger_thickness"], half_tw,
             z_head - p["trigger_length"] + 0.002))])
    return [("body", frustum(half_w, 0.0, half_w, z_shoulder, b0_m=half_d, b1_m=half_d)),
            ("body", frustum(half_w, z_shoulder, 1.3 * r_neck, z_neck, b0_m=half_d,
                             b1_m=1.3 * r_neck)),
            ("neck", frustum(r_neck, z_neck, r_neck, z_head, sides=16)),
            ("head", box((x_back, -0.5 * p["head_width"], z_head),
                         (x_front, 0.5 * p["head_width"], z_head + p["head_height"]))),
            ("nozzle", frustum(0.005, x_front - 0.001, 0.004, x_front + p["nozzle_length"],
                               axis="x", sides=12, center=(0.0, z_nozzle))),
            ("trigger", trigger)]


def _box(p):
    length, width, height, lip = p["length"], p["width"], p["height"], p["lid_lip"]
    z_lid = height - p["lid_height"]
    return [("body", box((0.0, 0.0, 0.0), (length, width, z_lid))),
            ("lid", box((-lip, -lip, z_lid), (length + lip, width + lip, height)))]


def _book(p):
    length, width, thick, cover = p["length"], p["width"], p["thickness"], p["cover_thickness"]
    inset = p["page_inset"]
    return [("cover", box((0.0, 0.0, 0.0), (length, width, cover))),
            ("cover", box((0.0, 0.0, thick - cover), (length, width, thick))),
            ("spine", box((0.0, 0.0, 0.0), (length, 1.5 * cover, thick))),
            ("pages", box((inset, cover, cover), (length - inset, width - inset, thick - cover)))]


def _wrench(p):
    length, half_w, half_t = p["length"], 0.5 * p["handle_width"], 0.5 * p["thickness"]
    r_head, half_gap = 0.5 * p["head_width"], 0.5 * p["jaw_opening"]
    x_bridge = length + 0.3 * r_head
    x_tip = length + 1.3 * r_head

    def jaw(sign):
        inner, outer = sign * half_gap, sign * r_head
        return np.vstack([box((x_bridge - 0.001, min(inner, outer), -half_t),
                              (x_bridge, max(inner, outer), half_t)),
                          box((x_tip - 0.001, min(inner, sign * 0.7 * r_head), -half_t),
                              (x_tip, max(inner, sign * 0.7 * r_head), half_t))])

    return [("handle", box((0.0, -half_w, -0.8 * half_t), (length, half_w, 0.8 * half_t))),
            ("handle", frustum(1.2 * half_w, -0.8 * half_t, 1.2 * half_w, 0.8 * half_t,
                               sides=16)),
            ("head", box((length - 0.6 * r_head, -r_head, -half_t), (x_bridge, r_head, half_t))),
            ("jaw", jaw(1.0)), ("jaw", jaw(-1.0))]


CATEGORIES = (
    CategorySpec("hammer", "claw hammer lying flat: handle along +x, head along y", (
        "grip", "handle", "head", "face", "claw"), {
        "handle_length": (0.22, 0.28), "handle_width": (0.026, 0.034),
        "handle_thickness": (0.018, 0.026), "head_length": (0.10, 0.13), "head_size": (0.022, 0.03),
        "face_length": (0.01, 0.015), "claw_length": (0.03, 0.045)}, 1500.0, _hammer),
    CategorySpec("screwdriver", "screwdriver lying flat, handle at -x, tip at +x", ("handle", "shaft", "tip"), {
        "handle_length": (0.08, 0.11), "handle_radius": (0.013, 0.017), "shaft_length": (0.07, 0.14),
        "shaft_radius": (0.0025, 0.004), "tip_length": (0.008, 0.012)}, 1600.0, _screwdriver),
    CategorySpec("knife", "kitchen knife lying flat on its side, blade to +x", ("handle", "bolster", "blade"), {
        "handle_length": (0.10, 0.13), "handle_width": (0.02, 0.028), "handle_thickness": (0.014, 0.02),
        "bolster_length": (0.008, 0.015), "blade_length": (0.10, 0.17), "blade_height": (0.025, 0.045),
        "blade_thickness": (0.0015, 0.0025)}, 2500.0, _knife),
    CategorySpec("spatula", "turner lying flat, flat head at +x", ("handle", "neck", "head"), {
        "handle_length": (0.11, 0.15), "handle_width": (0.022, 0.03), "handle_thickness": (0.012, 0.018),
        "neck_length": (0.05, 0.08), "neck_width": (0.01, 0.015), "neck_thickness": (0.004, 0.006),
        "head_length": (0.07, 0.10), "head_width": (0.06, 0.09), "head_thickness": (0.002, 0.004)},
        1800.0, _spatula),
    CategorySpec("toothbrush", "chunky (electric-style) toothbrush lying flat, bristles up (+z) at +x",
                 ("handle", "neck", "head", "bristles"), {
        "handle_length": (0.11, 0.14), "handle_width": (0.022, 0.028), "handle_thickness": (0.02, 0.026),
        "neck_length": (0.025, 0.035), "neck_width": (0.007, 0.01), "head_length": (0.022, 0.03),
        "head_width": (0.010, 0.013), "head_thickness": (0.004, 0.006),
        "bristle_height": (0.009, 0.013)}, 1400.0, _toothbrush),
    CategorySpec("flashlight", "flashlight lying along x, head at +x, switch on top", (
        "tail", "body", "head", "lens", "switch"), {
        "body_radius": (0.012, 0.018), "body_length": (0.10, 0.15), "head_radius": (0.018, 0.025),
        "head_length": (0.03, 0.045), "tail_length": (0.01, 0.015), "switch_height": (0.002, 0.004)},
        1000.0, _flashlight),
    CategorySpec("spray_bottle", "trigger spray bottle standing upright, nozzle to +x", (
        "body", "neck", "head", "nozzle", "trigger"), {
        "body_width": (0.06, 0.08), "body_depth": (0.035, 0.05), "body_height": (0.12, 0.17),
        "shoulder_height": (0.015, 0.025), "neck_radius": (0.012, 0.016), "neck_height": (0.03, 0.045),
        "head_length": (0.06, 0.075), "head_width": (0.022, 0.03), "head_height": (0.03, 0.04),
        "nozzle_length": (0.01, 0.015), "trigger_length": (0.025, 0.035),
        "trigger_width": (0.012, 0.018), "trigger_thickness": (0.008, 0.012)}, 850.0, _spray_bottle),
    CategorySpec("box", "closed box with an overlapping lid, standing on its bottom", ("body", "lid"), {
        "length": (0.08, 0.2), "width": (0.05, 0.1), "height": (0.05, 0.12),
        "lid_height": (0.01, 0.02), "lid_lip": (0.002, 0.004)}, 300.0, _box),
    CategorySpec("book", "hardback book lying flat, spine along x at -y", ("cover", "spine", "pages"), {
        "length": (0.15, 0.24), "width": (0.1, 0.16), "thickness": (0.015, 0.04),
        "cover_thickness": (0.002, 0.003), "page_inset": (0.002, 0.004)}, 550.0, _book),
    CategorySpec("wrench", "open-end wrench lying flat, jaws at +x", ("handle", "head", "jaw"), {
        "length": (0.15, 0.21), "handle_width": (0.014, 0.02), "thickness": (0.005, 0.008),
        "head_width": (0.035, 0.05), "jaw_opening": (0.010, 0.017)}, 7800.0, _wrench),
)
