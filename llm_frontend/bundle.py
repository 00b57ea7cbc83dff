"""A trained front end on disk: model, tokenizer and grasp codec in one folder.

Layout of a bundle folder::

    model/            GraspLLM checkpoint (lm/ in Hugging Face format, point modules, graspllm.json)
    tokenizer/        Hugging Face tokenizer with the special tokens
    codec.json        per-hand bin bounds (`tokenizer.GraspCodec`)
    bundle.json       format version, hands, number of points the encoder was trained on, training config

Writes go to a temporary sibling folder renamed into place, so a bundle is complete or absent.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from llm_frontend.tokenizer import GraspCodec, SpecialIds, special_ids

BUNDLE_VERSION = 1


class BundleError(ValueError):
    """A bundle folder that is missing, incomplete or of another version."""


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
        meta = {"version": BUNDLE_VERSION, "hands": list(codec.hands), "num_points": int(num_points), **(info or {})}
        (staging / "bundle.json").write_text(json.dumps(meta, indent=2, default=str) + "\n")
    return directory


def load_bundle(directory: str | Path) -> Bundle:
    """Read a bundle folder offline; the model comes back in eval mode on CPU.

    Raises:
        BundleError: the folder or one of its parts is missing, or its version differs.
    """
    from transformers import AutoTokenizer

    from llm_frontend.model import GraspLLM

    directory = Path(directory)
    if not directory.is_dir():
        raise BundleError(f"model folder not found: {directory} (train one with `python -m llm_frontend.train`)")
    for part in ("bundle.json", "codec.json", "tokenizer", "model"):
        if not (directory / part).exists():
            raise BundleError(f"{directory} is not a front-end bundle: {part} is missing")
    info = json.loads((directory / "bundle.json").read_text())
    if info.get("version") != BUNDLE_VERSION:
        raise BundleError(f"{directory} has bundle version {info.get('version')!r}; this code reads {BUNDLE_VERSION}")
    codec = GraspCodec.from_json(json.loads((directory / "codec.json").read_text()))
    tokenizer = AutoTokenizer.from_pretrained(directory / "tokenizer", local_files_only=True)
    try:
        model = GraspLLM.load(directory / "model")
    except ValueError as error:
        raise BundleError(str(error)) from error
    model.eval()
    return Bundle(model, tokenizer, special_ids(tokenizer, codec.hands, codec.num_bins), codec,
                  int(info["num_points"]), info)
