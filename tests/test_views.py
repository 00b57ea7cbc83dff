"""What a user sees: every view opens framed on the grasp with a caption; the dataset browser.

The browser tests open the pages in headless Chromium (Debian's `chromium`; `.ci/run` installs
it) at 1280 x 900 and measure, from screenshots, the share of the frame that the hand and the
object cover: pixels that change when the test hides the scene (hand, object, contacts) in the
same page. A page framed like MeshCat's default (grid to the horizon, the hand a speck) covers
under 0.1 %; the bar is 5 %.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import pytest

from graspopt import objects, views, viz
from graspopt.dataset import browse, cli as dataset_cli
from graspopt.dataset.tables import load_grasp_rows, row_to_record
from graspopt.screenshot import coverage, find_chromium, read_png, rendered_dom, screenshot

DATASET = Path(__file__).resolve().parents[1] / "data" / "multigraspset_mini"
MUG = "mug-s0-188d427e"  # the demo's object (library mug, seed 0)
MIN_DRAWN = 0.05
IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")


def _barrett_on_mug(count: int):
    rows = [r for r in load_grasp_rows(DATASET, hand="barrett") if r["object_id"] == MUG][:count]
    return [row_to_record(r) for r in rows], [r["detailed_annotation"] for r in rows]


# --- framing, captions, colours (no browser) ---------------------------------------------------

def test_the_camera_looks_at_the_object_centre_from_the_nearest_distance_that_shows_object_and_hand():
    obj = objects.load_object("mug")
    vertices = obj.vertices_O + [0.01, 0.0, 0.0]
    hand_points = np.array([[0.0, 0.0, 0.25], [0.1, 0.0, 0.0]])
    frame = views.frame_camera(vertices, hand_points, margin_m=0.02, fov_deg=60, padding=1.0)
    assert np.allclose(frame.target_O, [0.01, 0.0, 0.0], atol=1e-9)  # bounding-box centre
    # every point is inside the 60 degree cone; the outermost one on its edge
    axis = (frame.target_O - frame.camera_O) / frame.distance_m
    points = np.vstack([vertices, hand_points])
    rays = points - frame.camera_O
    angles = np.degrees(np.arccos(np.clip(rays @ axis / np.linalg.norm(rays, axis=1), -1, 1)))
    assert angles.max() < 30 + 1e-6 and angles.max() > 20
    smaller = views.frame_camera(obj.vertices_O, fov_deg=60)
    assert smaller.distance_m < frame.distance_m  # distance follows size
    assert views.frame_camera(obj.vertices_O * 2, fov_deg=60).distance_m == pytest.approx(2 * smaller.distance_m)


def test_the_caption_names_hand_object_instruction_and_the_verification_result_and_reason():
    records, _ = _barrett_on_mug(1)
    record = records[0].with_updates(instruction="grasp the mug by its body")
    text = "\n".join(views.caption_for(record).lines())
    assert "barrett hand on mug-s0-188d427e" in text and "Instruction: grasp the mug by its body" in text
    assert "Verification (lift): passed" in text
    failed = record.with_updates(metrics={"verification": {"protocol": "lift", "passed": False, "reason": "slipped 3 cm"}})
    assert "Verification (lift): failed - slipped 3 cm" in views.caption_for(failed).lines()
    assert "Verification: not verified" in views.caption_for(record.with_updates(metrics={})).lines()
    unrefined = record.with_updates(metrics={"refine": {"success": False, "reason": "no force closure"}})
    assert "Verification: not verified - refinement failed: no force closure" in views.caption_for(unrefined).lines()


def test_contact_markers_are_coloured_by_finger_and_the_palm_apart():
    records, _ = _barrett_on_mug(1)
    fingers = ("finger_1", "finger_2", "finger_3")
    markers = views.contact_markers(records[0], fingers)
    assert markers and all(len(m.point_O) == 3 for m in markers)
    colours = {views.finger_colour(fingers, f) for f in fingers + ("palm",)}
    assert len(colours) == 4
    assert {views.finger_colour(fingers, m.finger) for m in markers} <= colours
    assert views.part_legend(["body", "handle"])[1].colour == views.hex_colour(views.part_colour(1))


def test_the_overlay_goes_before_the_closing_body_tag_and_replaces_the_title():
    page = "<html><head><title>Drake MeshCat</title></head><body><div>x</div></body></html>"
    out = views.inject_overlay(page, "<p id='o'></p>", title="barrett on mug")
    assert out.index("<p id='o'>") < out.index("</body>") and "<title>barrett on mug</title>" in out


# --- browser ---------------------------------------------------------------------------------

def _chromium() -> None:
    if find_chromium() is None:
        if IN_CI:
            pytest.fail("Chromium is required in CI; .ci/run installs it (apt-get install chromium)")
        pytest.skip("Chromium is not installed here (apt-get install chromium, or set CHROMIUM=/path); "
                    "the browser tests need it")


HIDE_MESHCAT_SCENE = ("<script>(function hide(){if(typeof viewer==='undefined'){return setTimeout(hide,10);}"
                      "['drake','contacts'].forEach(function(n){viewer.set_property([n],'visible',false);});"
                      "setTimeout(hide,50);})();</script>")
HIDE_OVERLAY = "<style>#graspopt-overlay{display:none !important}</style>"


def _variant(page: Path, suffix: str, extra: str) -> Path:
    """A copy of ``page`` (same folder, so relative links hold) with ``extra`` before </body>."""
    text = page.read_text()
    at = text.rfind("</body>")
    out = page.with_name(f"{page.stem}.{suffix}.html")
    out.write_text(text[:at] + extra + text[at:] if at >= 0 else text + extra)
    return out


def meshcat_drawn_fraction(page: Path, shots: Path) -> float:
    """Share of a 1280 x 900 frame that the scene (hand, object, contacts) covers in a MeshCat page."""
    bare = screenshot(_variant(page, "bare", HIDE_OVERLAY), shots / f"{page.stem}-bare.png")
    empty = screenshot(_variant(page, "empty", HIDE_OVERLAY + HIDE_MESHCAT_SCENE), shots / f"{page.stem}-empty.png")
    return _changed(read_png(bare), read_png(empty))


def _changed(a: np.ndarray, b: np.ndarray, tolerance: int = 12) -> float:
    return float((np.abs(a.astype(int) - b.astype(int)).max(axis=-1) > tolerance).mean())


def _caption_drawn(page: Path, shots: Path, bare_png: Path) -> float:
    """Share of the frame the overlay (caption, legend, controls) changes."""
    shown = screenshot(page, shots / f"{page.stem}-shown.png")
    return _changed(read_png(shown), read_png(bare_png))


@pytest.mark.slow
def test_a_meshcat_view_opens_on_the_grasp_with_its_caption_and_steps_through_grasps(tmp_path):
    _chromium()
    records, annotations = _barrett_on_mug(3)
    page = tmp_path / "barrett.html"
    page.write_text(viz.records_html("barrett", objects.load_object("mug"), records, annotations))
    drawn = meshcat_drawn_fraction(page, tmp_path)
    assert drawn >= MIN_DRAWN, f"hand and object cover {100 * drawn:.2f} % of the frame"
    assert _caption_drawn(page, tmp_path, tmp_path / "barrett-bare.png") > 0.005
    dom = rendered_dom(page)
    assert "barrett hand on mug-s0-188d427e" in dom and "Verification (lift): passed" in dom
    assert f"{records[0].record_id}" in dom and "1 / 3" in dom
    second = rendered_dom(f"{page}#grasp=2")  # the step control's state, as a link
    assert records[1].record_id in second.split("id=\"graspopt-caption\"", 1)[1][:600] and "2 / 3" in second


@pytest.mark.slow
def test_a_generate_page_is_framed_and_captioned_with_the_instruction(tmp_path):
    _chromium()
    from graspopt.record import record_to_dict
    from llm_frontend import generate

    records, _ = _barrett_on_mug(2)
    results = [record_to_dict(r.with_updates(instruction="Use the Barrett hand to grasp the mug by its body."))
               for r in records]
    page = generate.write_view(tmp_path / "language.html", objects.load_object("mug"), results)
    drawn = meshcat_drawn_fraction(page, tmp_path)
    assert drawn >= MIN_DRAWN, f"hand and object cover {100 * drawn:.2f} % of the frame"
    assert "Instruction: Use the Barrett hand to grasp the mug by its body." in rendered_dom(page)


@pytest.fixture(scope="module")
def small_site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site") / "site"
    report = browse.build_site(DATASET, out, object_ids=[MUG, "bottle-s4-de0b20f5"])
    return out, report


def test_browse_writes_an_index_and_one_page_per_object(small_site):
    out, report = small_site
    assert report.objects == 2 and sorted(p.name for p in (out / "objects").iterdir()) == [
        "bottle-s4-de0b20f5.html", f"{MUG}.html"]
    rows = [r for r in load_grasp_rows(DATASET) if r["object_id"] == MUG]
    page = (out / "objects" / f"{MUG}.html").read_text()
    data = json.loads(page.split("id='gp-data'>", 1)[1].split("</script>", 1)[0])
    assert len(data["grasps"]) == len(rows) == report.grasps - sum(
        r["object_id"] == "bottle-s4-de0b20f5" for r in load_grasp_rows(DATASET))
    assert page.count("class='gp-card'") == len(rows) and "low level" in page and "high level" in page
    assert "http://" not in page and "https://" not in page  # nothing from the network
    for hand in sorted({r["hand"] for r in rows}):
        assert (out / "assets" / f"hand-{hand}.js").is_file() and f"assets/hand-{hand}.js" in page


def test_browse_refuses_to_replace_a_folder_it_did_not_write(tmp_path, capsys):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep")
    assert dataset_cli.main(["browse", "--dataset", str(DATASET), "--out", str(tmp_path / "mine")]) == 2
    assert "not a site folder" in capsys.readouterr().err
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep"
    assert dataset_cli.main(["browse", "--dataset", str(DATASET), "--out", str(tmp_path / "s"), "--object", "nope"]) == 2


@pytest.mark.slow
def test_browse_index_and_an_object_page_render_in_chromium(small_site, tmp_path):
    _chromium()
    out, _ = small_site
    index_dom = rendered_dom(out / "index.html")
    assert f"objects/{MUG}.html" in index_dom and "barrett" in index_dom and "Grasps per hand and split" in index_dom
    index_png = read_png(screenshot(out / "index.html", tmp_path / "index.png"))
    assert coverage(index_png).fraction > 0.01  # the tables are drawn
    page = out / "objects" / f"{MUG}.html"
    clean = read_png(screenshot(f"{page}#clean", tmp_path / "clean.png"))
    empty = read_png(screenshot(f"{page}#clean&empty", tmp_path / "empty.png"))
    drawn = _changed(clean, empty)
    assert drawn >= MIN_DRAWN, f"hand and object cover {100 * drawn:.2f} % of the frame"
    dom = rendered_dom(page)
    caption = dom.split("id=\"gp-caption\"", 1)[1][:800]
    assert "hand on mug-s0-188d427e" in caption and "Verification (lift): passed" in caption
    shown = read_png(screenshot(page, tmp_path / "shown.png"))
    assert _changed(shown, clean) > 0.02  # caption, legend and cards are drawn around the view
    assert dom.count("data-painted=\"1\"") >= 1  # thumbnails in view were drawn (lazily)


@pytest.mark.slow
def test_browse_builds_the_mini_dataset_site_in_under_a_minute_of_cpu(tmp_path):
    started = time.process_time()
    report = browse.build_site(DATASET, tmp_path / "site")
    cpu_s = time.process_time() - started
    assert report.objects == 100 and report.grasps == 5010
    assert cpu_s < 60, f"{cpu_s:.0f} CPU s"


def test_generate_html_needs_a_mesh_not_a_point_cloud(tmp_path, capsys):
    from llm_frontend import generate

    code = generate.main(["--points", str(tmp_path / "cloud.npy"), "--instruction", "grasp the mug",
                          "--html", str(tmp_path / "view.html")])
    assert code == 2 and "--html needs the object's mesh" in capsys.readouterr().err
