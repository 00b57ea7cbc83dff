"""Special-token strings and sentinel ids of the dataset's conversations and the front end, in one place.

Conversations (`graspopt.conversation`) write `POINT_CLOUD_TOKEN` where the object's points enter
the prompt and `GRASP_PLACEHOLDER` where a grasp is answered; the front end's tokenizer replaces
the placeholder with `NUM_BINS`-way bin tokens (`bin_token`) after a hand token (`hand_token`).
It lives on the `graspopt` side (no torch) because the dataset writes these strings;
`llm_frontend.constants` re-exports it.
"""

from __future__ import annotations

import operator
import re

# Where the assistant answers with a grasp; the tokenizer expands it into bin tokens.
GRASP_PLACEHOLDER = "<grasp>"
# Where the object's point-cloud features are spliced into the prompt (first human turn).
POINT_CLOUD_TOKEN = "<point_cloud>"
# Label value that the cross-entropy loss ignores (prompt tokens, padding).
IGNORE_INDEX = -100
# Bins per grasp value (seed paper: 384).
NUM_BINS = 384

_HAND_NAME = re.compile(r"^[a-z0-9_]+$")


def hand_token(name: str) -> str:
    """The special token naming hand `name`, e.g. ``<hand_allegro>``.

    Raises:
        ValueError: `name` is not a registry-style hand name (lower case, digits, underscores).
    """
    if not isinstance(name, str) or not _HAND_NAME.match(name):
        raise ValueError(f"hand names are lower case letters, digits and underscores; got {name!r}")
    return f"<hand_{name}>"


def bin_token(index: int, num_bins: int = NUM_BINS) -> str:
    """The special token of grasp bin `index` (0 <= index < num_bins), e.g. ``<bin_17>``.

    Raises:
        ValueError: `index` is not an integer in [0, num_bins).
    """
    try:
        value = operator.index(index)  # accepts numpy integers, refuses floats
    except TypeError:
        value = None
    if isinstance(index, bool) or value is None or not 0 <= value < num_bins:
        raise ValueError(f"bin index must be an integer in [0, {num_bins}), got {index!r}")
    return f"<bin_{value}>"
