"""A static site to look at a dataset: an index of objects x hands, one page per object.

    python -m graspopt.dataset browse --dataset data/multigraspset_mini --out site/

``index.html`` lists every object (category, split) with its grasp count per hand, and the totals
per hand and split. ``objects/<object id>.html`` shows the object's grasps: a large 3-D view of the
selected grasp (drag to orbit, wheel to zoom) with its caption, and per grasp a card with a
thumbnail view, its contacts, its annotation and a sample of its conversations (one per level:
low, mid, high). Views are drawn by a small WebGL2 renderer (``site_assets/viewer.js``, no
network, no libraries) only when they scroll into view. The object's mesh is stored once per page;
each hand's meshes once per site (``assets/hand-<name>.js``); a grasp is its link poses X_OL
(from the hand's forward kinematics), its contact points and its camera, framed like every other
view (`graspopt.views`). Append ``#clean`` to a page's URL to show only the 3-D view, ``#grasp=K``
to open it on grasp K (1-based).

Frames and units: O (object frame, z up), metres.
"""

from __future__ import annotations

import html
import json
import time
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from graspopt import views
from graspopt.dataset.tables import DatasetError, load_conversations, load_grasp_rows, read_objects, row_to_record

ASSETS = Path(__file__).resolve().parent / "site_assets"
SITE_MARKER = ".graspopt-site"
LEVELS = ("low", "mid", "high")
DECIMALS = 4  # 0.1 mm (and 1e-4 in rotations): far below what a page shows
VIEWER_FOV_DEG = 45.0  # the site viewer's vertical field of view


@dataclass(frozen=True)
class BrowseReport:
    """What `build_site` wrote: counts, total bytes of the site, and seconds taken."""

    objects: int
    grasps: int
    files: int
    bytes: int
    seconds: float


def _round(values: Iterable[float]) -> list[float]:
    return [round(float(v), DECIMALS) for v in values]


def _shape_mesh(shape) -> "Any":
    """A trimesh of a Drake shape in its own frame G (m); boxes, spheres, cylinders, capsules,
    ellipsoids and meshes (the primitives the hands use)."""
    import trimesh
    from pydrake.geometry import Box, Capsule, Convex, Cylinder, Ellipsoid, Mesh, Sphere

    if isinstance(shape, Box):
        return trimesh.creation.box(extents=[shape.width(), shape.depth(), shape.height()])
    if isinstance(shape, Sphere):
        return trimesh.creation.icosphere(subdivisions=1, radius=shape.radius())
    if isinstance(shape, Cylinder):
        return trimesh.creation.cylinder(radius=shape.radius(), height=shape.length(), sections=16)
    if isinstance(shape, Capsule):
        return trimesh.creation.capsule(height=shape.length(), radius=shape.radius(), count=[10, 10])
    if isinstance(shape, Ellipsoid):
        sphere = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
        sphere.apply_scale([shape.a(), shape.b(), shape.c()])
        return sphere
    if isinstance(shape, (Mesh, Convex)):
        mesh = trimesh.load(shape.filename(), force="mesh")
        mesh.apply_scale(shape.scale3() if hasattr(shape, "scale3") else shape.scale())
        return mesh.convex_hull if isinstance(shape, Convex) else mesh
    raise DatasetError(f"cannot draw a {type(shape).__name__} hand geometry")


class HandModel:
    """A hand's meshes (per link, in the link frame L) and its forward kinematics (X_OL per grasp)."""

    def __init__(self, name: str):
        from graspopt import hands

        self.spec = hands.load_hand_spec(name)
        self.kinematics = hands.HandKinematics(self.spec)
        plant, inspector = self.kinematics.plant, self.kinematics.scene_graph.model_inspector()
        self.links: list[str] = []
        self.geometries: list[dict[str, Any]] = []
        for body_index in plant.GetBodyIndices(self.kinematics.model):
            body = plant.get_body(body_index)
            shapes = plant.GetVisualGeometriesForBody(body) or plant.GetCollisionGeometriesForBody(body)
            if not shapes:
                continue
            link = len(self.links)
            self.links.append(body.name())
            for geometry in shapes:
                mesh = _shape_mesh(inspector.GetShape(geometry))
                mesh.apply_transform(inspector.GetPoseInFrame(geometry).GetAsMatrix4())
                properties = inspector.GetIllustrationProperties(geometry)
                rgba = properties.GetPropertyOrDefault("phong", "diffuse", None) if properties else None
                colour = views.hex_colour((rgba.r(), rgba.g(), rgba.b())) if rgba is not None else "#999999"
                self.geometries.append({"link": link, "colour": colour, "positions": _round(mesh.vertices.ravel()),
                                        "indices": [int(i) for i in mesh.faces.ravel()]})

    def asset_js(self) -> str:
        """``assets/hand-<name>.js``: registers the meshes in ``window.GRASPSITE_HANDS``."""
        payload = {"name": self.spec.name, "links": self.links, "geometries": self.geometries,
                   "fingers": list(self.spec.fingers)}
        return ("window.GRASPSITE_HANDS = window.GRASPSITE_HANDS || {};\n"
                f"window.GRASPSITE_HANDS[{json.dumps(self.spec.name)}] = {views.script_json(payload)};\n")

    def link_poses(self, record) -> tuple[list[list[float]], np.ndarray]:
        """(per drawn link the 12 numbers of X_OL: rotation rows then translation, m; link origins (L, 3))."""
        X = self.kinematics.link_poses(record.X_OH(), self.spec.joint_vector(record.joints))
        poses, origins = [], []
        for link in self.links:
            matrix = X[link].GetAsMatrix34()
            poses.append(_round(matrix[:, :3].ravel()) + _round(matrix[:, 3]))
            origins.append(matrix[:, 3])
        return poses, np.array(origins)


def _object_payload(obj) -> dict[str, Any]:
    """The object's mesh in O (m) with one index list per part and its colour."""
    parts = []
    for index, name in enumerate(obj.part_names):
        faces = obj.faces[obj.face_labels == index]
        if len(faces):
            parts.append({"name": name, "colour": views.hex_colour(views.part_colour(index)),
                          "indices": [int(i) for i in faces.ravel()]})
    return {"id": obj.object_id, "positions": _round(obj.vertices_O.ravel()), "parts": parts}


def _conversation_sample(conversations: Sequence[dict]) -> list[dict]:
    """Per level the first conversation (by id) that asks for this grasp, as {level, id, type, turns}."""
    sample = []
    for level in LEVELS:
        matches = sorted((c for c in conversations if c.get("level") == level), key=lambda c: c["id"])
        if matches:
            chosen = matches[0]
            sample.append({"level": level, "id": chosen["id"], "type": chosen["type"],
                           "turns": [(t.get("from", ""), t.get("value", "")) for t in chosen["conversations"]]})
    return sample


def _conversation_html(sample: Sequence[dict]) -> str:
    if not sample:
        return "<p class='gp-muted'>no conversations</p>"
    blocks = []
    for item in sample:
        turns = "".join(f"<div class='gp-turn gp-{html.escape(who)}'><b>{html.escape(who)}:</b> "
                        f"{html.escape(text)}</div>" for who, text in item["turns"])
        blocks.append(f"<details><summary>{html.escape(item['level'])} level <span class='gp-muted'>"
                      f"({html.escape(item['type'])}, {html.escape(item['id'])})</span></summary>{turns}</details>")
    return "".join(blocks)


def _page(title: str, body: str, scripts: Sequence[str] = (), depth: int = 0) -> str:
    prefix = "../" * depth
    tags = "".join(f"<script src='{prefix}{html.escape(s)}'></script>" for s in scripts)
    return (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<meta name='viewport' content='width=device-width'>"
            f"<link rel='stylesheet' href='{prefix}assets/site.css'></head><body>{body}{tags}</body></html>\n")


def _grasp_entry(index: int, row: dict, hand: HandModel, obj, conversations: Sequence[dict]) -> tuple[dict, str]:
    """(the grasp's data for the viewer, its card's HTML); ``index`` is its place on the page."""
    record = row_to_record(row)
    poses, origins = hand.link_poses(record)
    markers = views.contact_markers(record, tuple(hand.spec.fingers))
    points = np.vstack([origins] + [np.array([m.point_O for m in markers]).reshape(-1, 3)])
    frame = views.frame_camera(obj.vertices_O, points, fov_deg=VIEWER_FOV_DEG)
    caption = views.caption_for(record, obj.object_id, row.get("detailed_annotation"))
    data = {"id": record.record_id, "hand": record.hand, "poses": poses, "caption": caption.html(),
            "contacts": [_round(m.point_O) + [views.hex_colour(m.rgba)] for m in markers],
            "target": _round(frame.target_O), "eye": _round(frame.camera_O)}
    verification = caption.verification or "not verified"
    contacts = ", ".join(f"{html.escape(f)} on {html.escape(p)}" for f, p in sorted(record.contacts.items())) or "none"
    card = (f"<div class='gp-card' id='{html.escape(record.record_id)}' data-grasp='{index}'>"
            f"<canvas class='gp-thumb' width='240' height='180' data-grasp='{index}'></canvas>"
            f"<div class='gp-card-text'><div class='gp-title'>{html.escape(record.record_id)}</div>"
            f"<div>{html.escape(record.hand)} &middot; <span class='gp-{'pass' if verification == 'passed' else 'fail'}'>"
            f"{html.escape(verification)}</span></div>"
            f"<div>{html.escape(row.get('detailed_annotation') or '')}</div>"
            f"<div class='gp-muted'>contacts: {contacts}</div>{_conversation_html(_conversation_sample(conversations))}"
            f"</div></div>")
    return data, card


def object_page(obj, entry: dict, rows: Sequence[dict], hand_models: dict[str, HandModel],
                conversations_by_grasp: dict[str, list[dict]]) -> str:
    """The HTML page of one object: main view, legend, and one card per grasp (hands sorted)."""
    grasps, cards = [], []
    for index, row in enumerate(rows):
        data, card = _grasp_entry(index, row, hand_models[row["hand"]], obj,
                                  conversations_by_grasp.get(row["record_id"], ()))
        grasps.append(data)
        cards.append(card)
    hands_here = sorted({row["hand"] for row in rows})
    fingers = {h: hand_models[h].spec.fingers for h in hands_here}
    legend = views.part_legend(obj.part_names)
    finger_rows = "".join(views.legend_html(views.finger_legend(tuple(fingers[h])), f"{h} contacts")
                          for h in hands_here)
    counts = ", ".join(f"{h} {sum(r['hand'] == h for r in rows)}" for h in hands_here)
    payload = {"object": _object_payload(obj), "grasps": grasps, "fov": VIEWER_FOV_DEG}
    body = (f"<header><a href='../index.html'>&larr; all objects</a><h1>{html.escape(obj.object_id)}</h1>"
            f"<p>{html.escape(entry.get('category', obj.category))} &middot; split <b>{html.escape(entry.get('split', '?'))}</b>"
            f" &middot; parts {html.escape(', '.join(obj.part_names))} &middot; {len(rows)} grasps ({html.escape(counts)})</p></header>"
            f"<section id='gp-main'><canvas id='gp-view' width='760' height='540'></canvas>"
            f"<div id='gp-side'><div id='gp-caption'>{grasps[0]['caption'] if grasps else 'no grasps'}</div>"
            f"<div id='gp-legend'>{views.legend_html(legend)}{finger_rows}</div>"
            f"<p class='gp-muted'>Drag to orbit, wheel to zoom; click a grasp below to view it.</p></div></section>"
            f"<section id='gp-cards'>{''.join(cards)}</section>"
            f"<script type='application/json' id='gp-data'>{views.script_json(payload)}</script>")
    scripts = [f"assets/hand-{h}.js" for h in hands_here] + ["assets/viewer.js"]
    return _page(f"{obj.object_id} - grasps", body, scripts, depth=1)


def index_page(name: str, objects_info: dict[str, dict], counts: dict[str, dict[str, int]], hands: Sequence[str],
               conversation_counts: dict[str, int]) -> str:
    """The index: totals per hand and split, then one row per object (category, split, grasps per hand)."""
    splits = ("train", "val", "test")
    per_split = {h: defaultdict(int) for h in hands}
    for object_id, by_hand in counts.items():
        for hand, n in by_hand.items():
            per_split[hand][objects_info[object_id].get("split", "?")] += n
    total = sum(sum(v.values()) for v in counts.values())
    head = "".join(f"<th>{html.escape(s)}</th>" for s in splits)
    summary = "".join(f"<tr><td>{html.escape(h)}</td>" + "".join(f"<td>{per_split[h][s]}</td>" for s in splits)
                      + f"<td>{sum(per_split[h].values())}</td></tr>" for h in hands)
    conv = ", ".join(f"{s} {conversation_counts.get(s, 0):,}" for s in splits)
    rows = []
    for object_id in sorted(counts, key=lambda o: (objects_info[o].get("category", ""), o)):
        info = objects_info[object_id]
        cells = "".join(f"<td>{counts[object_id].get(h, '') or ''}</td>" for h in hands)
        rows.append(f"<tr><td><a href='objects/{html.escape(object_id)}.html'>{html.escape(object_id)}</a></td>"
                    f"<td>{html.escape(info.get('category', ''))}</td><td>{html.escape(info.get('split', ''))}</td>"
                    f"{cells}<td>{sum(counts[object_id].values())}</td></tr>")
    hand_head = "".join(f"<th>{html.escape(h)}</th>" for h in hands)
    body = (f"<header><h1>{html.escape(name)}</h1><p id='gp-summary'>{total:,} grasps of {len(hands)} hands on "
            f"{len(counts)} objects; conversations: {conv}.</p></header>"
            f"<h2>Grasps per hand and split</h2><table class='gp-table'><tr><th>hand</th>{head}<th>total</th></tr>{summary}</table>"
            f"<h2>Objects</h2><table class='gp-table' id='gp-objects'><tr><th>object</th><th>category</th><th>split</th>"
            f"{hand_head}<th>total</th></tr>{''.join(rows)}</table>")
    return _page(f"{name} - browser", body)


def build_site(dataset_dir: str | Path, out_dir: str | Path, name: str | None = None,
               object_ids: Sequence[str] | None = None) -> BrowseReport:
    """Write the static site of ``dataset_dir`` to ``out_dir`` (replaced as a whole, atomically).

    ``out_dir`` must be absent, empty or an earlier site (it holds the marker file ``.graspopt-site``).
    ``object_ids``: only these objects (default: every object with a grasp).
    """
    from graspopt import objects as object_library
    from graspopt.fileio import atomic_directory

    started = time.perf_counter()
    dataset_dir, out_dir = Path(dataset_dir), Path(out_dir)
    if out_dir.exists() and (not out_dir.is_dir() or (any(out_dir.iterdir()) and not (out_dir / SITE_MARKER).is_file())):
        raise DatasetError(f"{out_dir} exists and is not a site folder written by browse; choose another --out")
    objects_info = read_objects(dataset_dir)
    rows = load_grasp_rows(dataset_dir)
    if object_ids is not None:
        unknown = sorted(set(object_ids) - {row["object_id"] for row in rows})
        if unknown:
            raise DatasetError(f"no grasps of {', '.join(unknown)} in {dataset_dir}")
        rows = [row for row in rows if row["object_id"] in set(object_ids)]
    if not rows:
        raise DatasetError(f"{dataset_dir} has no grasps")
    kept_objects = {row["object_id"] for row in rows}
    conversations = [c for c in load_conversations(dataset_dir) if c["object_id"] in kept_objects]
    by_grasp: dict[str, list[dict]] = defaultdict(list)
    for conversation in conversations:
        if conversation.get("level") and len(conversation["grasp_ids"]) == 1:
            by_grasp[conversation["grasp_ids"][0]].append(conversation)
    conversation_counts: dict[str, int] = defaultdict(int)
    for conversation in conversations:
        conversation_counts[conversation["split"]] += 1
    rows_by_object: dict[str, list[dict]] = defaultdict(list)
    for row in rows:
        rows_by_object[row["object_id"]].append(row)
    hands = sorted({row["hand"] for row in rows})
    hand_models = {h: HandModel(h) for h in hands}
    counts = {o: {h: sum(r["hand"] == h for r in rs) for h in hands if any(r["hand"] == h for r in rs)}
              for o, rs in rows_by_object.items()}
    with atomic_directory(out_dir) as stage:
        stage.chmod(0o755)  # mkdtemp makes 0700 folders; a site is for reading
        (stage / "assets").mkdir()
        (stage / "objects").mkdir()
        (stage / SITE_MARKER).write_text("written by python -m graspopt.dataset browse; replaced on rebuild\n")
        for asset in ("viewer.js", "site.css"):
            (stage / "assets" / asset).write_text((ASSETS / asset).read_text())
        for hand, model in hand_models.items():
            (stage / "assets" / f"hand-{hand}.js").write_text(model.asset_js())
        for object_id, object_rows in rows_by_object.items():
            obj = object_library.load_object(object_id)
            ordered = sorted(object_rows, key=lambda r: (r["hand"], r["record_id"]))
            page = object_page(obj, objects_info.get(object_id, {}), ordered, hand_models, by_grasp)
            (stage / "objects" / f"{object_id}.html").write_text(page)
        (stage / "index.html").write_text(index_page(name or dataset_dir.name, objects_info, counts, hands,
                                                     conversation_counts))
    files = [p for p in out_dir.rglob("*") if p.is_file()]
    return BrowseReport(len(rows_by_object), len(rows), len(files), sum(p.stat().st_size for p in files),
                        time.perf_counter() - started)
