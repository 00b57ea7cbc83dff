"""A trained front end on disk: model, tokenizer and grasp codec in one folder.

Layout of a bundle folder::

    model/            GraspLLM checkpoint (lm/ in Hugging Face format, point modules, graspllm.json)
    tokenizer/        Hugging Face tokenizer with the special tokens
    codec.json        per-hand bin bounds and position frame (`codec.GraspCodec`)
    bundle.json       format version, hands, number of points the encoder was trained on, training
                      config, and ``sha256``: relative path -> SHA-256 of every other file

Writes go to a temporary sibling folder renamed into place, so a bundle is complete or absent.
Loading checks the bundle before torch reads a byte of it: every JSON file parses, every
``.safetensors`` header is well formed and its tensors exactly cover the file, and every file
listed in ``sha256`` is present with that hash (`check_bundle_files`). A bundle written before
hashes were recorded still loads (the other checks run); add them with

    python -m llm_frontend.bundle --rehash models/graspllm/tiny-mini
"""

from __future__ import annotations

import argparse
import hashlib
import json
import struct
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from llm_frontend.codec import CodecError, GraspCodec
from llm_frontend.tokenizer import SpecialIds, special_ids

BUNDLE_VERSION = 1
HASHES_KEY = "sha256"
# Bytes per element of the safetensors dtypes.
_DTYPE_BYTES = {"BOOL": 1, "U8": 1, "I8": 1, "F8_E4M3": 1, "F8_E5M2": 1, "I16": 2, "U16": 2, "F16": 2, "BF16": 2,
                "I32": 4, "U32": 4, "F32": 4, "I64": 8, "U64": 8, "F64": 8}
_MAX_HEADER_BYTES = 100_000_000  # the safetensors format's own limit


class BundleError(ValueError):
    """A bundle folder that is missing, incomplete, corrupt or of another version; the message is
    one line and names the bad file."""


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split())


def file_hashes(directory: str | Path) -> dict[str, str]:
    """Relative POSIX path -> SHA-256 hex digest of every file under `directory` but bundle.json."""
    directory = Path(directory)
    files = sorted(p for p in directory.rglob("*") if p.is_file())
    return {p.relative_to(directory).as_posix(): file_hashes_of(p) for p in files
            if p.relative_to(directory).as_posix() != "bundle.json"}


def check_safetensors_header(path: str | Path) -> None:
    """Check a .safetensors file's layout without reading its tensors: an 8-byte little-endian
    header length, a JSON header of {name: {dtype, shape, data_offsets}}, and tensors whose byte
    ranges match their dtype and shape and exactly tile the data after the header.

    Raises:
        BundleError: naming the file and what is wrong.
    """
    path = Path(path)
    size = path.stat().st_size
    with path.open("rb") as handle:
        prefix = handle.read(8)
        if len(prefix) < 8:
            raise BundleError(f"{path} is not a safetensors file: {size} bytes, shorter than its header length")
        (length,) = struct.unpack("<Q", prefix)
        if not 0 < length <= min(_MAX_HEADER_BYTES, size - 8):
            raise BundleError(f"{path} is corrupt: header length {length} does not fit a {size}-byte file")
        raw = handle.read(length)
    try:
        header = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise BundleError(f"{path} is corrupt: its header is not JSON ({_one_line(error)})") from error
    if not isinstance(header, dict):
        raise BundleError(f"{path} is corrupt: its header is not a JSON object")
    ranges = []
    for name, entry in header.items():
        if name == "__metadata__":
            continue
        try:
            dtype, shape, (begin, end) = entry["dtype"], entry["shape"], entry["data_offsets"]
            count = 1
            for dim in shape:
                count *= dim if isinstance(dim, int) and dim >= 0 else -(1 << 62)
            valid = dtype in _DTYPE_BYTES and isinstance(begin, int) and isinstance(end, int) and 0 <= begin <= end
        except (KeyError, TypeError, ValueError):
            valid = False
        if not valid or end - begin != count * _DTYPE_BYTES[dtype]:
            raise BundleError(f"{path} is corrupt: tensor {name!r} has an invalid dtype, shape or byte range")
        ranges.append((begin, end))
    position = 0
    for begin, end in sorted(ranges):
        if begin != position:
            raise BundleError(f"{path} is corrupt: its tensors leave a gap or overlap at byte {position}")
        position = end
    if position != size - 8 - length:
        raise BundleError(f"{path} is corrupt or truncated: its header describes {position} bytes of tensors, "
                          f"the file holds {size - 8 - length}")


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise BundleError(f"{path} is corrupt: not valid JSON ({_one_line(error)})") from error


def check_bundle_files(directory: str | Path, hashes: bool = True) -> dict:
    """Check a bundle folder's files without loading the model; returns bundle.json's content.

    Checks: the required parts exist; every .json file parses and bundle.json is an object of this
    `BUNDLE_VERSION`; every .safetensors header is sound (`check_safetensors_header`); and, when
    `hashes` and bundle.json records them, every listed file exists with its SHA-256.

    Raises:
        BundleError: one line naming the first bad file.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise BundleError(f"model folder not found: {directory} (train one with `python -m llm_frontend.train`)")
    for part in ("bundle.json", "codec.json", "tokenizer", "model"):
        if not (directory / part).exists():
            raise BundleError(f"{directory} is not a front-end bundle: {part} is missing")
    info = _read_json(directory / "bundle.json")
    if not isinstance(info, dict):
        raise BundleError(f"{directory / 'bundle.json'} is corrupt: not a JSON object")
    if info.get("version") != BUNDLE_VERSION:
        raise BundleError(f"{directory} has bundle version {info.get('version')!r}; this code reads {BUNDLE_VERSION}")
    recorded = info.get(HASHES_KEY) if hashes else None
    if recorded is not None and not (isinstance(recorded, dict) and all(isinstance(v, str) for v in recorded.values())):
        raise BundleError(f"{directory / 'bundle.json'} is corrupt: '{HASHES_KEY}' is not a map of file -> hash")
    for name, expected in (recorded or {}).items():
        if Path(name).is_absolute() or ".." in Path(name).parts:
            raise BundleError(f"{directory / 'bundle.json'} lists a file outside the bundle: {name!r}")
        path = directory / name
        if not path.is_file():
            raise BundleError(f"{path} is missing (bundle.json lists it)")
        if file_hashes_of(path) != expected:
            raise BundleError(f"{path} is corrupt: its SHA-256 differs from the one bundle.json records")
    for path in sorted(directory.rglob("*.json")):
        _read_json(path)
    for path in sorted(directory.rglob("*.safetensors")):
        check_safetensors_header(path)
    return info


def file_hashes_of(path: Path) -> str:
    """SHA-256 hex digest of one file."""
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def rehash_bundle(directory: str | Path, force: bool = False) -> dict[str, str]:
    """Record the SHA-256 of every file of a bundle in its bundle.json (atomically); weights untouched.

    The files are checked first (JSON, safetensors headers). Hashes already recorded must still
    match unless `force` (so a corrupted file is not blessed by accident).

    Returns:
        The recorded hashes.

    Raises:
        BundleError: a file is corrupt, or (without `force`) differs from its recorded hash.
    """
    from graspopt.fileio import atomic_write

    directory = Path(directory)
    info = check_bundle_files(directory, hashes=not force)
    hashes = file_hashes(directory)
    info[HASHES_KEY] = hashes
    atomic_write(directory / "bundle.json", json.dumps(info, indent=2, default=str) + "\n")
    return hashes


@dataclass
class Bundle:
    """What generation needs: the model (eval mode), its tokenizer, ids, codec and metadata."""

    model: Any
    tokenizer: Any
    ids: SpecialIds
    codec: GraspCodec
    num_points: int
    info: dict

    @property
    def hands(self) -> tuple[str, ...]:
        return self.codec.hands


def save_bundle(directory: str | Path, model, tokenizer, codec: GraspCodec, num_points: int,
                info: Mapping[str, Any] | None = None) -> Path:
    """Write a bundle folder atomically (replacing an old one only when the new one is complete)."""
    from graspopt.fileio import atomic_directory

    directory = Path(directory)
    with atomic_directory(directory) as staging:
        model.save(staging / "model")
        tokenizer.save_pretrained(staging / "tokenizer")
        (staging / "codec.json").write_text(json.dumps(codec.to_json(), indent=1) + "\n")
        meta = {"version": BUNDLE_VERSION, "hands": list(codec.hands), "num_points": int(num_points), **(info or {}),
                HASHES_KEY: file_hashes(staging)}
        (staging / "bundle.json").write_text(json.dumps(meta, indent=2, default=str) + "\n")
    return directory


def load_bundle(directory: str | Path, check_hashes: bool = True) -> Bundle:
    """Read a bundle folder offline; the model comes back in eval mode on CPU.

    `check_hashes` False skips the SHA-256 comparison (for multi-gigabyte language models loaded
    often); the JSON and safetensors-header checks always run.

    Raises:
        BundleError: the folder or one of its parts is missing, corrupt (`check_bundle_files`) or
            unreadable, or its version differs.
    """
    from transformers import AutoTokenizer

    from llm_frontend.model import GraspLLM

    directory = Path(directory)
    info = check_bundle_files(directory, hashes=check_hashes)
    try:
        num_points = int(info["num_points"])
    except (KeyError, TypeError, ValueError) as error:
        raise BundleError(f"{directory / 'bundle.json'} is incomplete: no valid num_points ({error!r})") from error
    codec_json = _read_json(directory / "codec.json")
    try:
        codec = GraspCodec.from_json(codec_json)
    except (CodecError, KeyError, TypeError, ValueError, AttributeError) as error:
        raise BundleError(f"{directory / 'codec.json'} is not a grasp codec: {_one_line(error)}") from error
    try:
        tokenizer = AutoTokenizer.from_pretrained(directory / "tokenizer", local_files_only=True)
    except Exception as error:  # noqa: BLE001 - tokenizers raises its own exception types
        raise BundleError(f"{directory / 'tokenizer'} cannot be read: {_one_line(error)}") from error
    try:
        model = GraspLLM.load(directory / "model")
    except ValueError as error:
        raise BundleError(_one_line(error)) from error
    model.eval()
    layout = info.get("train_config") or {}  # which special tokens the conversations use (ablations turn some off)
    ids = special_ids(tokenizer, codec.hands, codec.num_bins, bool(layout.get("scale_token", True)),
                      bool(layout.get("hand_token", True)))
    return Bundle(model, tokenizer, ids, codec, num_points, info)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m llm_frontend.bundle",
                                     description="Check a front-end bundle's files, or record their hashes.")
    parser.add_argument("directory", type=Path, help="a bundle folder (e.g. models/graspllm/tiny-mini)")
    parser.add_argument("--rehash", action="store_true",
                        help="record the SHA-256 of every file in bundle.json (the weights are not changed)")
    parser.add_argument("--force", action="store_true", help="with --rehash: replace hashes that no longer match")
    args = parser.parse_args(argv)
    try:
        if args.rehash:
            hashes = rehash_bundle(args.directory, args.force)
            print(f"{args.directory}: recorded the SHA-256 of {len(hashes)} files in bundle.json")
        else:
            info = check_bundle_files(args.directory)
            count = len(info.get(HASHES_KEY) or {})
            print(f"{args.directory}: ok" + (f", {count} file hashes match" if count else
                                            " (no file hashes recorded; add them with --rehash)"))
    except (BundleError, OSError) as error:
        print(f"error: {_one_line(error)}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
