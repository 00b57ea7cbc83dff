"""Front-end bundles are checked on load: file hashes, safetensors headers and JSON, one-line errors."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from safetensors.numpy import save_file

from llm_frontend import bundle as bundles
from llm_frontend import evaluate, generate
from llm_frontend.bundle import BundleError, check_bundle_files, check_safetensors_header, load_bundle, save_bundle

SHIPPED = generate.SHIPPED_MODEL
WEIGHTS = "model/lm/model.safetensors"


@pytest.fixture
def copy(tmp_path) -> Path:
    """A private copy of the shipped bundle."""
    return Path(shutil.copytree(SHIPPED, tmp_path / "bundle"))


def _without_hashes(directory: Path) -> Path:
    info = json.loads((directory / "bundle.json").read_text())
    info.pop(bundles.HASHES_KEY, None)
    (directory / "bundle.json").write_text(json.dumps(info, indent=2))
    return directory


def _flip_a_weight_byte(path: Path) -> None:
    """Change one byte in the tensor data (after the header), leaving the layout valid."""
    data = bytearray(path.read_bytes())
    header = int.from_bytes(data[:8], "little")
    data[8 + header + 1000] ^= 0xFF
    path.write_bytes(bytes(data))


def _one_line_error(excinfo, *names: str) -> str:
    message = str(excinfo.value)
    assert "\n" not in message
    for name in names:
        assert name in message
    return message


# ----------------------------------------------------------------------------- the shipped bundle


def test_the_shipped_bundle_records_the_hash_of_every_file_and_they_match():
    info = check_bundle_files(SHIPPED)
    recorded = info[bundles.HASHES_KEY]
    assert recorded == bundles.file_hashes(SHIPPED)
    assert {WEIGHTS, "model/point_modules.safetensors", "codec.json", "tokenizer/tokenizer.json"} <= set(recorded)


def test_a_bundle_without_hashes_still_loads(copy):
    loaded = load_bundle(_without_hashes(copy))
    assert loaded.hands == ("allegro", "barrett", "jaco", "panda", "shadow") and loaded.num_points == 1024


# ----------------------------------------------------------------------------- corrupt files


def test_a_changed_weight_byte_is_caught_by_its_hash(copy):
    _flip_a_weight_byte(copy / WEIGHTS)
    with pytest.raises(BundleError) as excinfo:
        load_bundle(copy)
    _one_line_error(excinfo, "model.safetensors", "SHA-256")


@pytest.mark.parametrize("damage", ["truncate", "garble header", "bad length"])
def test_a_damaged_safetensors_file_is_named_even_without_hashes(copy, damage):
    path = _without_hashes(copy) / WEIGHTS
    data = path.read_bytes()
    if damage == "truncate":
        data = data[: len(data) // 2]
    elif damage == "garble header":
        data = data[:8] + b"#" * 40 + data[48:]
    else:
        data = (10 ** 12).to_bytes(8, "little") + data[8:]
    path.write_bytes(data)
    with pytest.raises(BundleError) as excinfo:
        load_bundle(copy)
    _one_line_error(excinfo, "model.safetensors", "corrupt")


@pytest.mark.parametrize("name", ["bundle.json", "codec.json", "tokenizer/tokenizer.json", "model/graspllm.json"])
def test_a_garbled_json_file_is_named(copy, name):
    path = _without_hashes(copy) / name  # with hashes, the hash would catch it first
    path.write_text(path.read_text()[:-40] + "}{,")
    with pytest.raises(BundleError) as excinfo:
        load_bundle(copy)
    _one_line_error(excinfo, name, "not valid JSON")


def test_a_listed_file_that_is_gone_is_named(copy):
    (copy / "model" / "point_modules.safetensors").unlink()
    with pytest.raises(BundleError, match="point_modules.safetensors is missing"):
        load_bundle(copy)


def test_safetensors_headers_are_checked_against_the_data(tmp_path):
    path = tmp_path / "t.safetensors"
    save_file({"a": np.zeros((2, 3), np.float32), "b": np.ones(4, np.int64)}, str(path))
    check_safetensors_header(path)  # a sound file passes
    data = path.read_bytes()
    header_length = int.from_bytes(data[:8], "little")
    header = json.loads(data[8: 8 + header_length])
    header["a"]["shape"] = [3, 3]  # claims more bytes than its range holds
    text = json.dumps(header, separators=(",", ":")).encode().ljust(header_length)
    path.write_bytes(data[:8] + text[:header_length] + data[8 + header_length:])
    with pytest.raises(BundleError, match="tensor 'a' has an invalid"):
        check_safetensors_header(path)
    path.write_bytes(data + b"\0" * 8)  # trailing bytes no tensor covers
    with pytest.raises(BundleError, match="truncated"):
        check_safetensors_header(path)


# ----------------------------------------------------------------------------- the commands


def test_generate_and_evaluate_exit_2_with_one_line_naming_the_bad_file(copy, capsys):
    _flip_a_weight_byte(copy / WEIGHTS)
    assert generate.main(["--model", str(copy), "--object", "mug", "--instruction", "grasp the mug"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "model.safetensors" in err and "Traceback" not in err
    assert evaluate.main(["--model", str(copy), "--per-cell", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "model.safetensors" in err


# ----------------------------------------------------------------------------- writing hashes


def test_save_bundle_records_hashes_that_load_checks(copy, tmp_path):
    loaded = load_bundle(copy)
    out = save_bundle(tmp_path / "saved", loaded.model, loaded.tokenizer, loaded.codec, loaded.num_points,
                      {"note": "resaved"})
    info = json.loads((out / "bundle.json").read_text())
    assert info[bundles.HASHES_KEY] == bundles.file_hashes(out) and info["note"] == "resaved"
    _flip_a_weight_byte(out / WEIGHTS)
    with pytest.raises(BundleError, match="SHA-256"):
        load_bundle(out)


def test_rehash_adds_hashes_without_touching_the_weights(copy, capsys):
    _without_hashes(copy)
    before = bundles.file_hashes(copy)
    assert bundles.main([str(copy), "--rehash"]) == 0
    assert "recorded the SHA-256 of" in capsys.readouterr().out
    assert bundles.file_hashes(copy) == before
    assert json.loads((copy / "bundle.json").read_text())[bundles.HASHES_KEY] == before
    assert bundles.main([str(copy)]) == 0 and "hashes match" in capsys.readouterr().out


def test_rehash_refuses_to_bless_a_changed_file_unless_forced(copy, capsys):
    _flip_a_weight_byte(copy / WEIGHTS)
    assert bundles.main([str(copy), "--rehash"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "model.safetensors" in err
    assert bundles.main([str(copy), "--rehash", "--force"]) == 0
    load_bundle(copy)  # the changed byte is a valid float: the bundle loads, with the new hash


def test_the_tiny_cloud_bundle_records_its_hashes_and_bins_positions_in_the_cloud_frame():
    directory = SHIPPED.parent / "tiny-cloud-mini"
    info = check_bundle_files(directory)
    assert info[bundles.HASHES_KEY] == {k: v for k, v in bundles.file_hashes(directory).items()
                                        if k != "train_log.jsonl"}
    codec = json.loads((directory / "codec.json").read_text())
    assert codec["version"] == 2 and codec["position_frame"] == "cloud"
    assert info["train_config"]["encoder_init"] and info["train_config"]["partial_view_probability"] > 0
