"""The numpy grasp codec: the wrist position in the cloud's frame, and old (version 1) codecs."""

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
    assert data["version"] == C.CODEC_VERSION == 2 and data["position_frame"] == "cloud"
    again = C.GraspCodec.from_json(json.loads(json.dumps(data)))
    assert again.position_frame == "cloud" and np.array_equal(again.bounds["allegro"].lower, codec.bounds["allegro"].lower)
    with pytest.raises(C.CodecError, match="version 7"):
        C.GraspCodec.from_json({**data, "version": 7})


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
