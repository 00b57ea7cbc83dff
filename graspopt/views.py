"""Framing shared by every view of a grasp: camera, colours, contact markers, captions, overlay.

Pure Python (no Drake, no browser), so the MeshCat pages (`graspopt.viz`), the dataset browser
(`graspopt.dataset.browse`) and the notebooks frame a grasp the same way:

- the camera looks at the centre of the object's bounding box (O's origin for library objects),
  from `CAMERA_DIRECTION_O`, at the nearest distance at which the object, the hand's links and
  the contacts are all inside the view (`frame_camera`);
- the object is coloured by part (`graspopt.scene.PART_COLOURS`, legend from `part_legend`);
- contact points (the record's ``contact_details``) are marked and coloured by finger
  (`finger_colour`, `contact_markers`);
- a caption names the hand, the object, the instruction (if any) and the verification result
  and reason (`caption_for`);
- `overlay_html` injects caption, legend and (several grasps) a step-through control into a page.

Frames and units: points in O (object frame, z up), metres.
"""

from __future__ import annotations

import html
import json
import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from graspopt.geometry import X_AXIS, Z_AXIS, tangent_basis
from graspopt.record import PALM

# Vertical field of view of MeshCat's default camera (three.js PerspectiveCamera), degrees.
MESHCAT_FOV_DEG = 75.0
# Direction from the target to the camera, in O: in front (-y), to the right (+x), above (+z).
CAMERA_DIRECTION_O = (0.9, -1.3, 0.75)
BACKGROUND_RGB = (1.0, 1.0, 1.0)
# Finger marker colours, distinct from the part colours; the palm is near black.
FINGER_COLOURS = (
    (0.94, 0.20, 0.90, 1.0),
    (0.20, 0.85, 0.85, 1.0),
    (0.75, 0.94, 0.27, 1.0),
    (1.00, 0.88, 0.10, 1.0),
    (0.98, 0.55, 0.65, 1.0),
    (0.40, 0.30, 0.95, 1.0),
)
PALM_COLOUR = (0.12, 0.12, 0.12, 1.0)
CONTACT_RADIUS_M = 0.006
MAX_CAPTION_LINE = 160  # characters shown of a caption line; the rest in its tooltip


def part_colour(index: int) -> tuple[float, float, float, float]:
    """RGBA (0..1) of the object's part number ``index`` (the scene's colour table, cycled)."""
    from graspopt.scene import PART_COLOURS

    return PART_COLOURS[index % len(PART_COLOURS)]


def hex_colour(rgba: Sequence[float]) -> str:
    """'#rrggbb' of an RGB(A) colour with channels in 0..1."""
    return "#" + "".join(f"{int(round(255 * min(max(float(c), 0.0), 1.0))):02x}" for c in rgba[:3])


def finger_colour(fingers: Sequence[str], finger: str | None) -> tuple[float, float, float, float]:
    """RGBA of a finger's contact markers: by its index in the hand's ``fingers``; palm (or an
    unknown finger) near black."""
    if finger is None or finger == PALM or finger not in fingers:
        return PALM_COLOUR
    return FINGER_COLOURS[list(fingers).index(finger) % len(FINGER_COLOURS)]


@dataclass(frozen=True)
class LegendEntry:
    """One swatch of a legend: what it names and its '#rrggbb' colour; ``kind`` 'part' or 'finger'."""

    name: str
    colour: str
    kind: str


def part_legend(part_names: Sequence[str]) -> list[LegendEntry]:
    """The object's parts with their colours, in part-index order."""
    return [LegendEntry(name, hex_colour(part_colour(i)), "part") for i, name in enumerate(part_names)]


def finger_legend(fingers: Sequence[str], used: Sequence[str] | None = None) -> list[LegendEntry]:
    """The hand's fingers (only those in ``used`` if given; 'palm' last) with their marker colours."""
    names = [f for f in fingers if used is None or f in used]
    if used is not None and PALM in used:
        names.append(PALM)
    return [LegendEntry(f, hex_colour(finger_colour(fingers, f)), "finger") for f in names]


@dataclass(frozen=True)
class ContactMarker:
    """A contact point to draw: ``point_O`` (3,) in O, metres; the touching finger and part."""

    point_O: tuple[float, float, float]
    finger: str
    part: str
    rgba: tuple[float, float, float, float]


def contact_markers(record, fingers: Sequence[str]) -> list[ContactMarker]:
    """Markers for a record's ``contact_details`` (those with a ``point_O``), coloured by finger."""
    markers = []
    for detail in record.contact_details or ():
        point = detail.get("point_O")
        if point is None or len(point) != 3:
            continue
        finger = detail.get("finger") or "palm"
        markers.append(ContactMarker(tuple(float(x) for x in point), finger, str(detail.get("part", "")),
                                     finger_colour(fingers, finger)))
    return markers


@dataclass(frozen=True)
class CameraFrame:
    """Where the camera is: ``target_O`` and ``camera_O`` (3,) in O, metres; ``radius_m`` is the
    radius of the sphere around the target that the view must show."""

    target_O: np.ndarray
    camera_O: np.ndarray
    radius_m: float

    @property
    def distance_m(self) -> float:
        """Distance from the camera to the target, m."""
        return float(np.linalg.norm(np.asarray(self.camera_O) - np.asarray(self.target_O)))


def object_centre(vertices_O: np.ndarray) -> np.ndarray:
    """Centre of the axis-aligned bounding box of the vertices (O's origin for library objects)."""
    vertices_O = np.asarray(vertices_O, float)
    return (vertices_O.min(axis=0) + vertices_O.max(axis=0)) / 2


def frame_camera(vertices_O: np.ndarray, extra_points_O: np.ndarray | None = None, margin_m: float = 0.04,
                 fov_deg: float = MESHCAT_FOV_DEG, direction_O: Sequence[float] = CAMERA_DIRECTION_O,
                 padding: float = 1.08) -> CameraFrame:
    """Camera looking at the object's centre, at the nearest distance that shows the object and
    ``extra_points_O`` (each with a ball of ``margin_m`` around it).

    Args:
        vertices_O: (N, 3) object vertices in O, m.
        extra_points_O: (M, 3) points that must be in view too (hand link origins, contacts), m.
        margin_m: radius of the ball around each extra point that must be in view (link volumes), m.
        fov_deg: the camera's vertical field of view, degrees; the horizontal one is taken to be
            no smaller (a landscape or square view).
        direction_O: direction from target to camera (normalised here).
        padding: the distance is multiplied by this (1: the outermost point touches an edge).

    Returns:
        The frame. With d the viewing direction, h = fov / 2 and, per point p relative to the
        target, depth p.d and lateral offset l = max(|p.u|, |p.v|) (u, v perpendicular to d), the
        distance is padding * max(p.d + (l + margin / cos h) / tan h): every point is inside the
        view's cone. ``radius_m`` is the largest distance of a point (plus margin) from the target.
    """
    target = object_centre(vertices_O)
    points = np.asarray(vertices_O, float).reshape(-1, 3) - target
    margins = np.zeros(len(points))
    if extra_points_O is not None and len(extra_points_O):
        extra = np.asarray(extra_points_O, float).reshape(-1, 3) - target
        points = np.vstack([points, extra])
        margins = np.concatenate([margins, np.full(len(extra), float(margin_m))])
    direction = np.asarray(direction_O, float)
    direction = direction / np.linalg.norm(direction)
    u, v = tangent_basis(direction, helpers=(Z_AXIS, X_AXIS))  # lateral extents: any perpendicular pair
    half = math.radians(fov_deg) / 2
    lateral = np.maximum(np.abs(points @ u), np.abs(points @ v))
    distance = padding * float(np.max(points @ direction + (lateral + margins / math.cos(half)) / math.tan(half)))
    radius = max(float(np.max(np.linalg.norm(points, axis=1) + margins)), 1e-3)
    distance = max(distance, radius * 1.05)  # never inside the scene
    return CameraFrame(target, target + distance * direction, radius)


@dataclass(frozen=True)
class Caption:
    """What a view says about one grasp. ``verification``: 'passed', 'failed' or None (not
    verified); ``reason`` why it failed (empty when it passed)."""

    hand: str
    object_id: str
    instruction: str | None = None
    protocol: str | None = None
    verification: str | None = None
    reason: str = ""
    record_id: str | None = None
    contacts: dict[str, str] = field(default_factory=dict)
    annotation: str | None = None

    def lines(self) -> list[str]:
        """The caption as plain-text lines (what the HTML shows)."""
        head = f"{self.hand} hand on {self.object_id}" + (f" - {self.record_id}" if self.record_id else "")
        lines = [head]
        if self.instruction:
            lines.append(f"Instruction: {self.instruction}")
        if self.annotation:
            lines.append(f"Annotation: {self.annotation}")
        if self.contacts:
            lines.append("Contacts: " + ", ".join(f"{f} on {p}" for f, p in sorted(self.contacts.items())))
        if self.verification is None:
            lines.append("Verification: not verified" + (f" - {self.reason}" if self.reason else ""))
        else:
            result = f"Verification ({self.protocol or 'lift'}): {self.verification}"
            lines.append(result + (f" - {self.reason}" if self.reason else ""))
        return lines

    def html(self) -> str:
        """The caption as HTML (escaped); the first line bold, the verification line coloured."""
        out = []
        for index, line in enumerate(self.lines()):
            text = html.escape(line)
            if len(line) > MAX_CAPTION_LINE:  # e.g. a solver's report as a failure reason
                text = (f"<span title='{html.escape(line, quote=True)}'>"
                        f"{html.escape(line[:MAX_CAPTION_LINE - 1])}&hellip;</span>")
            if index == 0:
                out.append(f"<div class='gp-title'>{text}</div>")
            elif line.startswith("Verification"):
                cls = {"passed": "gp-pass", "failed": "gp-fail"}.get(self.verification or "", "gp-none")
                out.append(f"<div class='{cls}'>{text}</div>")
            else:
                out.append(f"<div>{text}</div>")
        return "".join(out)


def caption_for(record, object_id: str | None = None, annotation: str | None = None) -> Caption:
    """The caption of a `GraspRecord` (its metrics' ``verification`` block gives result and reason;
    an unverified record whose ``refine`` block failed says why)."""
    metrics = record.metrics or {}
    verification = metrics.get("verification") or {}
    passed = verification.get("passed")
    reason = str(verification.get("reason") or "")
    refine = metrics.get("refine") or {}
    if passed is None and refine and not refine.get("success", True):
        reason = f"refinement failed: {refine.get('reason') or 'no reason given'}"
    return Caption(
        hand=record.hand, object_id=object_id or record.object.ref, instruction=record.instruction,
        protocol=verification.get("protocol"),
        verification=None if passed is None else ("passed" if passed else "failed"),
        reason=reason, record_id=record.record_id,
        contacts=dict(record.contacts or {}), annotation=annotation)


def script_json(value: Any) -> str:
    """Compact JSON safe to place inside a <script> element (views and the dataset browser)."""
    return json.dumps(value, separators=(",", ":")).replace("</", "<\\/")


OVERLAY_CSS = """
#graspopt-overlay { font: 14px/1.35 system-ui, sans-serif; color: #222; }
#graspopt-overlay .gp-panel { position: fixed; background: rgba(255,255,255,0.92); border: 1px solid #ccc;
  border-radius: 6px; padding: 8px 10px; z-index: 10; max-width: 46vw; }
#graspopt-caption { top: 10px; left: 10px; }
#graspopt-legend { bottom: 10px; left: 10px; }
#graspopt-stepper { bottom: 10px; left: 50%; transform: translateX(-50%); white-space: nowrap; }
#graspopt-stepper input { width: 240px; vertical-align: middle; }
#graspopt-overlay .gp-title { font-weight: 600; }
#graspopt-overlay .gp-pass { color: #1a7f37; } #graspopt-overlay .gp-fail { color: #c62828; }
#graspopt-overlay .gp-none { color: #666; }
#graspopt-overlay .gp-swatch { display: inline-block; width: 11px; height: 11px; border-radius: 2px;
  margin: 0 4px 0 10px; vertical-align: -1px; border: 1px solid rgba(0,0,0,0.25); }
#graspopt-overlay .gp-dot { border-radius: 50%; }
"""

# Several grasps: the step control seeks MeshCat's animation (grasp i at t = i s), swaps the
# caption and re-frames the camera; `#clean` in the URL hides the overlay (for unannotated
# screenshots), `#grasp=K` opens on grasp K (1-based; combine as `#clean&grasp=2`).
OVERLAY_JS = """
(function () {
  var captions = %(captions)s, contactGroups = %(groups)s, step = %(step)s, distances = %(distances)s;
  var overlay = document.getElementById("graspopt-overlay");
  if (location.hash.indexOf("clean") >= 0) { overlay.style.display = "none"; }
  var caption = document.getElementById("graspopt-caption");
  var slider = document.getElementById("graspopt-slider");
  var counter = document.getElementById("graspopt-counter");
  var current = 0;
  function sceneReady() {
    return typeof viewer !== "undefined" && viewer.animator && viewer.animator.actions.length > 0;
  }
  function show(i) {
    current = Math.max(0, Math.min(captions.length - 1, i));
    caption.innerHTML = captions[current];
    if (slider) { slider.value = current; counter.textContent = (current + 1) + " / " + captions.length; }
    if (typeof viewer === "undefined") { return; }
    contactGroups.forEach(function (path, k) {
      try { viewer.set_property(path, "visible", k === current); } catch (e) {}
    });
    if (sceneReady()) { viewer.animator.pause(); viewer.animator.seek(current * step); }
    if (distances.length > current && viewer.camera && viewer.controls) {  // re-frame: same direction, this grasp's distance
      var offset = viewer.camera.position.clone().sub(viewer.controls.target);
      offset.setLength(distances[current]);
      viewer.camera.position.copy(viewer.controls.target).add(offset);
      viewer.controls.update();
    }
    viewer.set_dirty && viewer.set_dirty();
  }
  window.graspoptShow = show;
  if (slider) {
    slider.addEventListener("input", function () { show(parseInt(slider.value, 10)); });
    document.getElementById("graspopt-prev").addEventListener("click", function () { show(current - 1); });
    document.getElementById("graspopt-next").addEventListener("click", function () { show(current + 1); });
    document.addEventListener("keydown", function (e) {
      if (e.key === "ArrowLeft") { show(current - 1); } else if (e.key === "ArrowRight") { show(current + 1); }
    });
  }
  var wanted = /grasp=(\d+)/.exec(location.hash);  // #grasp=K opens on grasp K (1-based)
  if (wanted) { current = Math.max(0, Math.min(captions.length - 1, parseInt(wanted[1], 10) - 1)); }
  // The scene's commands arrive asynchronously; show the grasp once they have been handled.
  var tries = 0;
  (function settle() {
    if (captions.length > 1 && !sceneReady() && tries++ < 200) { setTimeout(settle, 25); return; }
    show(current);
  })();
})();
"""


def legend_html(entries: Sequence[LegendEntry], contacts_title: str = "Contacts") -> str:
    """Legend as HTML: 'Parts' swatches, then ``contacts_title`` dots (one per finger)."""
    parts = [e for e in entries if e.kind == "part"]
    fingers = [e for e in entries if e.kind == "finger"]
    out = []
    for title, group, cls in (("Parts", parts, "gp-swatch"), (contacts_title, fingers, "gp-swatch gp-dot")):
        if group:
            out.append(f"<div><b>{title}:</b>" + "".join(
                f"<span class='{cls}' style='background:{e.colour}'></span>{html.escape(e.name)}" for e in group)
                + "</div>")
    return "".join(out)


def overlay_html(captions: Sequence[Caption], legend: Sequence[LegendEntry], contact_groups: Sequence[list[str]] = (),
                 step_s: float = 1.0, distances_m: Sequence[float] = ()) -> str:
    """The overlay (caption, legend, step control for several grasps) as an HTML fragment.

    Args:
        captions: one per grasp, in animation order.
        legend: parts and fingers to name.
        contact_groups: per grasp, the MeshCat path (as a list of names) of its contact markers.
        step_s: animation time between grasps, s.
        distances_m: per grasp, the camera distance that frames it (the view keeps its direction).
    """
    if not captions:
        raise ValueError("a view needs at least one caption")
    stepper = ""
    if len(captions) > 1:
        stepper = (f"<div id='graspopt-stepper' class='gp-panel'><button id='graspopt-prev' title='previous grasp'>"
                   f"&#9664;</button> <input id='graspopt-slider' type='range' min='0' max='{len(captions) - 1}' "
                   f"value='0' step='1'> <button id='graspopt-next' title='next grasp'>&#9654;</button> "
                   f"<span id='graspopt-counter'>1 / {len(captions)}</span></div>")
    script = OVERLAY_JS % {"captions": script_json([c.html() for c in captions]),
                           "groups": script_json([list(g) for g in contact_groups]), "step": float(step_s),
                           "distances": script_json([round(float(d), 5) for d in distances_m])}
    return (f"<style>{OVERLAY_CSS}</style><div id='graspopt-overlay'>"
            f"<div id='graspopt-caption' class='gp-panel'>{captions[0].html()}</div>"
            f"<div id='graspopt-legend' class='gp-panel'>{legend_html(legend)}</div>{stepper}</div>"
            f"<script>{script}</script>")


def inject_overlay(page: str, fragment: str, title: str | None = None) -> str:
    """``page`` with ``fragment`` inserted just before its last ``</body>`` (appended if it has
    none) and its ``<title>`` replaced by ``title`` (if given)."""
    if title is not None and "<title>" in page:
        start, end = page.index("<title>"), page.index("</title>")
        page = page[:start] + f"<title>{html.escape(title)}" + page[end:]
    at = page.rfind("</body>")
    if at < 0:
        return page + fragment
    return page[:at] + fragment + page[at:]
