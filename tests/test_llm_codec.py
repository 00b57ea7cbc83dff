"""The numpy grasp codec: the wrist position in the cloud's frame, the grasp-centre anchor, and old
(version 1 and 2) codecs."""

import json
from pathlib import Path

import numpy as np
import pytest

import graspopt  # noqa: F401
from graspopt import hands
from graspopt.record import ObjectRef
from llm_frontend import codec as C
from llm_frontend.constants import NUM_BINS
from tests.test_llm_tokenizer import random_record

SHIPPED_CODEC = Path(__file__).resolve().parents[1] / "models" / "graspllm" / "tiny-mini" / "codec.json"


@pytest.fixture(scope="module")
def spec():
    return hands.load_hand_spec("allegro")


def _records(spec, count=30, object_id="mug-s0-test"):
    rng = np.random.default_rng(5)
    return [random_record(spec, rng, object_id) for _ in range(count)]


def test_cloud_frame_positions_round_trip_in_metres_within_half_a_scaled_bin(spec):
    records = _records(spec)
    frames = {"mug-s0-test": [C.CloudFrame([0.01, -0.02, 0.005], 0.08), C.CloudFrame([0.0, 0.0, 0.0], 0.1)]}
    codec = C.fit_codec(records, {"allegro": spec}, position_frame="cloud", frames=frames)
    bounds = codec.bounds["allegro"]
    assert bounds.names[:3] == ("x_r", "y_r", "z_r") and codec.position_frame == "cloud"
    for frame in frames["mug-s0-test"]:
        half_width_m = (bounds.upper[:3] - bounds.lower[:3]) / (2 * NUM_BINS) * frame.radius_m
        for record in records:
            values = codec.values(record, spec, frame)
            assert np.allclose(values[:3], (record.position_m - frame.origin_S) / frame.radius_m)
            back = codec.decode("allegro", codec.encode(record, spec, frame), spec, record.object, frame)
            assert np.all(np.abs(back.position_m - record.position_m) <= half_width_m + 1e-12)


def test_the_same_bins_decode_to_positions_scaled_by_the_cloud_radius(spec):
    codec = C.fit_codec(_records(spec), {"allegro": spec}, position_frame="cloud",
                        frames={"mug-s0-test": [C.CloudFrame(np.zeros(3), 0.1)]})
    bins = np.full(codec.num_values("allegro"), NUM_BINS // 3)
    small = codec.decode("allegro", bins, spec, ObjectRef("x"), C.CloudFrame(np.zeros(3), 0.05))
    large = codec.decode("allegro", bins, spec, ObjectRef("x"), C.CloudFrame([0.0, 0.0, 1.0], 0.2))
    assert np.allclose(large.position_m - [0.0, 0.0, 1.0], 4.0 * small.position_m)


def test_a_cloud_frame_codec_needs_the_frame_and_unknown_frames_are_refused(spec):
    records = _records(spec, 3)
    with pytest.raises(C.CodecError, match="cloud frames"):
        C.fit_codec(records, {"allegro": spec}, position_frame="cloud")
    codec = C.fit_codec(records, {"allegro": spec}, position_frame="cloud",
                        frames={"mug-s0-test": [C.CloudFrame(np.zeros(3), 0.1)]})
    with pytest.raises(C.CodecError, match="pass the cloud's CloudFrame"):
        codec.encode(records[0], spec)
    with pytest.raises(C.CodecError, match="unknown position frame"):
        C.GraspCodec(codec.bounds, NUM_BINS, "world")
    with pytest.raises(C.CodecError, match="positive radius"):
        C.CloudFrame(np.zeros(3), 0.0)


def test_codec_json_carries_version_and_position_frame(spec):
    codec = C.fit_codec(_records(spec, 5), {"allegro": spec}, position_frame="cloud",
                        frames={"mug-s0-test": [C.CloudFrame(np.zeros(3), 0.1)]})
    data = codec.to_json()
    assert data["version"] == 2 and data["position_frame"] == "cloud" and "anchors" not in data  # as before anchors
    again = C.GraspCodec.from_json(json.loads(json.dumps(data)))
    assert again.position_frame == "cloud" and np.array_equal(again.bounds["allegro"].lower, codec.bounds["allegro"].lower)
    with pytest.raises(C.CodecError, match="version 7"):
        C.GraspCodec.from_json({**data, "version": 7})


def _with_contacts(record, offset_H):
    """The record with two contact points whose centroid sits at ``offset_H`` (m) in its hand frame."""
    import dataclasses

    X = record.X_OH()
    points = [X.multiply(np.asarray(offset_H) + d) for d in ([0.01, 0, 0], [-0.01, 0, 0])]
    return dataclasses.replace(record, contact_details=[{"point_O": list(p), "part": "body"} for p in points])


def test_grasp_centre_offsets_are_the_mean_contact_centroid_in_the_hand_frame(spec):
    records = [_with_contacts(r, offset) for r, offset in zip(_records(spec, 2), ([0.05, 0.0, 0.1], [0.03, 0.02, 0.12]))]
    offsets = C.grasp_centre_offsets(records + _records(spec, 1))  # a record without contacts does not count
    assert np.allclose(offsets["allegro"], [0.04, 0.01, 0.11], atol=1e-12)


def test_a_grasp_centre_codec_bins_the_centre_and_decodes_the_wrist_back(spec):
    offset = np.array([0.04, 0.01, 0.11])
    records = [_with_contacts(r, offset) for r in _records(spec)]
    codec = C.fit_codec(records, {"allegro": spec}, anchor="grasp_centre")
    assert np.allclose(codec.anchor("allegro"), offset)
    wrist = C.fit_codec(records, {"allegro": spec})
    assert wrist.anchor("allegro") is None
    for record in records:
        centre_O = record.X_OH().multiply(offset)
        assert np.allclose(codec.values(record, spec)[:3], centre_O)  # the binned point is the grasp centre
        back = codec.decode("allegro", codec.encode(record, spec), spec, record.object)
        # half a position bin, plus the anchor's lever arm times the rotation's binning error
        assert np.linalg.norm(back.position_m - record.position_m) < 0.004
        assert np.allclose(back.X_OH().multiply(offset), centre_O, atol=0.002)
    with pytest.raises(C.CodecError, match="unknown position anchor"):
        C.fit_codec(records, {"allegro": spec}, anchor="palm")


def test_codec_json_version_3_carries_the_anchors_and_decodes_identically(spec):
    records = [_with_contacts(r, [0.04, 0.01, 0.11]) for r in _records(spec, 5)]
    codec = C.fit_codec(records, {"allegro": spec}, anchor="grasp_centre")
    data = json.loads(json.dumps(codec.to_json()))
    assert data["version"] == C.CODEC_VERSION == 3 and set(data["anchors"]) == {"allegro"}
    again = C.GraspCodec.from_json(data)
    bins = np.arange(codec.num_values("allegro")) * 11 % NUM_BINS
    one, two = (c.decode("allegro", bins, spec, ObjectRef("x")) for c in (codec, again))
    assert np.array_equal(one.position_m, two.position_m) and one.joints == two.joints
    with pytest.raises(C.CodecError, match="3 finite numbers"):
        C.GraspCodec.from_json({**data, "anchors": {"allegro": [0.0, float("nan"), 0.0]}})


def test_the_shipped_version_1_codec_reads_as_metres_in_the_object_frame_and_decodes_as_before(spec):
    data = json.loads(SHIPPED_CODEC.read_text())
    assert data["version"] == 1 and "position_frame" not in data
    codec = C.GraspCodec.from_json(data)
    assert codec.position_frame == "object"
    bounds = codec.bounds["allegro"]
    bins = np.arange(codec.num_values("allegro")) * 7 % NUM_BINS
    expected = C.from_bins(bins, bounds, codec.num_bins)  # version 1 decoding: bin centres, metres in O
    record = codec.decode("allegro", bins, spec, ObjectRef("x"))
    assert np.allclose(record.position_m, expected[:3], atol=1e-12)
    offset = np.array([0.1, -0.2, 0.3])  # a raw cloud centred at `offset` in its source frame
    moved = codec.decode("allegro", bins, spec, ObjectRef("x"), C.CloudFrame(offset, 0.07))
    assert np.allclose(moved.position_m, expected[:3] + offset, atol=1e-12)  # the radius plays no part


def test_the_codec_imports_neither_torch_nor_the_text_tokenizer():
    import subprocess
    import sys

    code = ("import sys, llm_frontend.codec, llm_frontend.views; "
            "print(sorted(m for m in ('torch', 'transformers', 'tokenizers', 'llm_frontend.tokenizer') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).resolve().parents[1])
    assert out.stdout.strip() == "[]"
