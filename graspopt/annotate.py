"""Contact annotation: which finger touches which object part, and how to say it in English.

`annotate` turns a grasp record's per-link `contact_details` into a `GraspAnnotation` (finger ->
part, plus the shared part when every contacting finger is on one part); `describe_detailed` and
`describe_general` render it canonically. The lexicon (category, part, finger and hand synonyms)
lives here too, as data, so that `graspopt.conversation` and any evaluator name things the same way.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from graspopt.record import PALM

# ----------------------------------------------------------------------------- lexicon (data)

# Display rank of anthropomorphic finger names; other names sort after these, naturally (finger_2 < finger_10).
FINGER_RANK = {"thumb": 0, "index": 1, "middle": 2, "ring": 3, "little": 4}

FINGER_SYNONYMS: dict[str, tuple[str, ...]] = {
    "thumb": ("thumb",),
    "index": ("index finger", "forefinger", "pointer finger"),
    "middle": ("middle finger", "long finger"),
    "ring": ("ring finger", "fourth finger"),
    "little": ("little finger", "pinky", "pinky finger"),
    PALM: ("palm",),
}
_ORDINALS = ("zeroth", "first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth", "ninth")
_NUMBERED_FINGER = re.compile(r"^finger_(\d+)$")
PAD_WORDS = ("pad", "finger", "jaw")  # how a finger of a two-finger gripper is called

CATEGORY_SYNONYMS: dict[str, tuple[str, ...]] = {
    "book": ("book", "hardback book", "hardcover"),
    "bottle": ("bottle", "capped bottle"),
    "bowl": ("bowl", "open bowl"),
    "box": ("box", "lidded box"),
    "can": ("can", "tin can", "drink can"),
    "cup": ("cup", "tumbler", "cup without a handle"),
    "flashlight": ("flashlight", "torch"),
    "hammer": ("hammer", "claw hammer"),
    "knife": ("knife", "kitchen knife"),
    "ladle": ("ladle", "soup ladle"),
    "mug": ("mug", "coffee mug", "cup with a handle"),
    "pan": ("pan", "frying pan", "skillet"),
    "pot": ("pot", "cooking pot", "stock pot"),
    "screwdriver": ("screwdriver",),
    "spatula": ("spatula", "turner"),
    "spray_bottle": ("spray bottle", "trigger sprayer"),
    "teapot": ("teapot", "tea pot"),
    "toothbrush": ("toothbrush", "electric toothbrush"),
    "wine_glass": ("wine glass", "stemmed glass", "goblet"),
    "wrench": ("wrench", "spanner", "open-end wrench"),
    "imported": ("object", "item"),
}

PART_SYNONYMS: dict[str, tuple[str, ...]] = {
    "handle": ("handle", "grip"),
    "rim": ("rim", "lip", "edge"),
    "body": ("body", "side", "main body"),
    "base": ("base", "bottom", "foot"),
    "cap": ("cap", "screw cap"),
    "lid": ("lid", "top", "cover"),
    "head": ("head",),
    "cover": ("cover", "hard cover"),
    "spine": ("spine", "back"),
    "pages": ("pages", "page block"),
    "neck": ("neck", "narrow neck"),
    "tail": ("tail", "tail end"),
    "lens": ("lens", "front lens"),
    "switch": ("switch", "button"),
    "grip": ("grip", "rubber grip"),
    "face": ("face", "striking face"),
    "claw": ("claw", "nail claw"),
    "shaft": ("shaft", "metal shaft"),
    "nozzle": ("nozzle", "spray nozzle"),
    "knob": ("knob", "lid knob"),
    "bristles": ("bristles", "brush bristles"),
    "jaw": ("jaw", "jaws"),
}
# Extra synonyms that only fit one category's part.
PART_SYNONYMS_BY_CATEGORY: dict[tuple[str, str], tuple[str, ...]] = {
    ("mug", "handle"): ("loop",),
    ("pot", "handle"): ("loop handle",),
    ("teapot", "handle"): ("loop",),
    ("hammer", "head"): ("hammerhead",),
    ("toothbrush", "head"): ("brush head",),
    ("pan", "handle"): ("long handle",),
}

HAND_SYNONYMS: dict[str, tuple[str, ...]] = {
    "allegro": ("the Allegro robot hand",),
    "shadow": ("the Shadow Dexterous Hand",),
    "panda": ("the Panda gripper", "the Franka gripper", "the Franka Emika Panda gripper"),
    "barrett": ("the BarrettHand", "the Barrett gripper"),
    "jaco": ("the Kinova Jaco hand", "the Jaco gripper"),
}

NUMBER_WORDS = ("no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten")


def _dedupe(items) -> tuple[str, ...]:
    return tuple(dict.fromkeys(items))


def finger_sort_key(finger: str) -> tuple:
    """Canonical order: thumb, index, middle, ring, little, then other names naturally, palm last."""
    natural = tuple(int(t) if t.isdigit() else t for t in re.split(r"(\d+)", finger))
    return (finger == PALM, FINGER_RANK.get(finger, len(FINGER_RANK)), natural)


def finger_phrases(finger: str, *, two_pad: bool = False) -> tuple[str, ...]:
    """Ways to name `finger` (canonical first). `two_pad`: the hand has exactly two fingers (pads)."""
    if finger in FINGER_SYNONYMS:
        return FINGER_SYNONYMS[finger]
    words = finger.replace("_", " ")
    if two_pad:
        return tuple(f"{words} {noun}" for noun in PAD_WORDS)
    match = _NUMBERED_FINGER.match(finger)
    if match:
        number = int(match[1])
        phrases = [f"finger {number}"]
        if number < len(_ORDINALS):
            phrases.append(f"{_ORDINALS[number]} finger")
        return tuple(phrases)
    return (words if "finger" in words else f"{words} finger",)


def category_phrases(category: str) -> tuple[str, ...]:
    """Nouns for an object category (canonical first), e.g. mug -> mug, coffee mug, cup with a handle."""
    return CATEGORY_SYNONYMS.get(category, (category.replace("_", " "),))


def part_phrases(part: str, part_names: Sequence[str] = (), category: str = "") -> tuple[str, ...]:
    """Nouns for `part` of an object with `part_names` (canonical first).

    A synonym is dropped when it is the name (or a synonym) of another part of the same object, so
    that "grip" never stands for a hammer's handle (hammers have a grip part as well).
    """
    candidates = (part.replace("_", " "), *PART_SYNONYMS.get(part, ()),
                  *PART_SYNONYMS_BY_CATEGORY.get((category, part), ()))
    taken = set()
    for other in part_names:
        if other != part:
            taken.add(other.replace("_", " "))
            taken.update(PART_SYNONYMS.get(other, ()))
            taken.update(PART_SYNONYMS_BY_CATEGORY.get((category, other), ()))
    return _dedupe([candidates[0], *(c for c in candidates[1:] if c not in taken)])


def _article(noun: str) -> str:
    return "an" if noun[:1].lower() in "aeiou" else "a"


def hand_phrases(hand: str) -> tuple[str, ...]:
    """Noun phrases (each with its determiner) naming `hand`, canonical first: "the Allegro hand", ...

    Derived from the name (title case + "hand"), plus `HAND_SYNONYMS` where there are any.
    """
    title = hand.replace("_", " ").title()
    generic = (f"the {title} hand", f"the {title} Hand", f"{_article(title)} {title} hand", f"the {title}",
               f"the {hand.replace('_', ' ')}")
    return _dedupe([*generic, *HAND_SYNONYMS.get(hand, ())])


def number_word(count: int) -> str:
    """ "three" for 3; digits from eleven on."""
    return NUMBER_WORDS[count] if 0 <= count < len(NUMBER_WORDS) else str(count)


def join_words(items: Sequence[str]) -> str:
    """English list: "a", "a and b", "a, b and c"."""
    items = list(items)
    if len(items) <= 1:
        return "".join(items)
    return f"{', '.join(items[:-1])} and {items[-1]}"


def join_finger_words(words: Sequence[str]) -> str:
    """Like `join_words`, sharing a trailing " finger": "thumb, index and middle finger"."""
    words = list(words)
    if len(words) > 1 and words[-1].endswith(" finger"):
        words = [w[: -len(" finger")] if w.endswith(" finger") else w for w in words[:-1]] + words[-1:]
    return join_words(words)


# ----------------------------------------------------------------------------- annotation


@dataclass(frozen=True)
class GraspAnnotation:
    """The contact pattern of one grasp.

    Attributes:
        hand: hand name.
        category: object category (names the object in descriptions).
        detailed: finger -> part it touches; the palm only appears when nothing else touches.
        general: the part every contacting finger touches, or None if they touch several parts.
        fingers_by_part: part -> contacting fingers (canonical finger order); parts in the order of
            their first finger.
        num_fingers: how many fingers (not counting the palm) touch the object.
        hand_fingers: every finger of the hand (its spec's names); two of them means a gripper whose
            fingers are pads.
    """

    hand: str
    category: str
    detailed: dict[str, str]
    general: str | None
    fingers_by_part: dict[str, tuple[str, ...]]
    num_fingers: int
    hand_fingers: tuple[str, ...] = ()

    @property
    def two_pad(self) -> bool:
        """True for a gripper whose only fingers are two pads (e.g. a parallel-jaw gripper)."""
        return len(self.hand_fingers) == 2

    @property
    def parts(self) -> tuple[str, ...]:
        return tuple(self.fingers_by_part)


def _record_fields(record_or_dict: Any) -> tuple[str, list[dict[str, Any]]]:
    if isinstance(record_or_dict, Mapping):
        return str(record_or_dict["hand"]), list(record_or_dict.get("contact_details") or [])
    return str(record_or_dict.hand), list(record_or_dict.contact_details or [])


def _finger_part(contacts: list[dict[str, Any]]) -> str:
    """The part with the most contact links; ties go to the nearest (smallest signed distance) contact."""
    counts = Counter(str(c["part"]) for c in contacts)
    top = max(counts.values())
    tied = [c for c in contacts if counts[str(c["part"])] == top]
    return str(min(tied, key=lambda c: (float(c.get("distance_m", 0.0)), str(c["part"])))["part"])


def annotate(record_or_dict: Any, category: str, *, hand_fingers: Sequence[str] | None = None) -> GraspAnnotation:
    """Annotate a grasp record (a `GraspRecord` or its JSON dict) from its `contact_details`.

    Args:
        record_or_dict: the grasp; finger names are the record's (i.e. its hand spec's).
        category: the object's category.
        hand_fingers: the hand's finger names; default: read from the hand's spec in the registry.

    Returns:
        The annotation; empty (no fingers, general None) when the record has no contacts.

    Raises:
        ValueError: a contact entry lacks `finger` or `part`.
    """
    hand, details = _record_fields(record_or_dict)
    if hand_fingers is None:
        from graspopt.hands import load_hand_spec

        hand_fingers = tuple(load_hand_spec(hand).fingers)
    by_finger: dict[str, list[dict[str, Any]]] = {}
    for index, contact in enumerate(details):
        if "finger" not in contact or "part" not in contact:
            raise ValueError(f"contact_details[{index}] of a '{hand}' grasp needs 'finger' and 'part': {contact}")
        by_finger.setdefault(str(contact["finger"]), []).append(contact)
    touching = {finger: _finger_part(items) for finger, items in by_finger.items()}
    detailed = {f: p for f, p in touching.items() if f != PALM} or touching  # palm only if nothing else
    detailed = {f: detailed[f] for f in sorted(detailed, key=finger_sort_key)}
    fingers_by_part: dict[str, tuple[str, ...]] = {}
    for finger, part in detailed.items():
        fingers_by_part[part] = (*fingers_by_part.get(part, ()), finger)
    return GraspAnnotation(
        hand=hand, category=category, detailed=detailed,
        general=next(iter(fingers_by_part)) if len(fingers_by_part) == 1 else None,
        fingers_by_part=fingers_by_part, num_fingers=sum(f != PALM for f in detailed),
        hand_fingers=tuple(hand_fingers))


def _object_words(annotation: GraspAnnotation) -> str:
    return f"the {category_phrases(annotation.category)[0]}"


def describe_detailed(annotation: GraspAnnotation) -> str:
    """Per-finger contacts, canonical English: "thumb and index finger on the handle and middle finger
    on the body of the mug"; a gripper with both pads on one part: "both pads on the rim of the mug";
    no contact: "no contact with the mug"."""
    obj = _object_words(annotation)
    if not annotation.detailed:
        return f"no contact with {obj}"
    if annotation.two_pad and annotation.num_fingers == 2 and annotation.general is not None:
        return f"both pads on the {annotation.general} of {obj}"
    groups = [f"{join_finger_words([finger_phrases(f, two_pad=annotation.two_pad)[0] for f in fingers])} "
              f"on the {part.replace('_', ' ')}" for part, fingers in annotation.fingers_by_part.items()]
    return f"{join_words(groups)} of {obj}"


def describe_general(annotation: GraspAnnotation) -> str | None:
    """The finger count on the shared part ("three fingers grasp the handle of the mug"), or None when
    the fingers touch several parts (or nothing)."""
    if annotation.general is None:
        return None
    part, obj = annotation.general.replace("_", " "), _object_words(annotation)
    if annotation.num_fingers == 0:
        return f"the palm rests against the {part} of {obj}"
    if annotation.two_pad and annotation.num_fingers == 2:
        return f"both pads grasp the {part} of {obj}"
    if annotation.num_fingers == 1:
        return f"one finger touches the {part} of {obj}"
    return f"{number_word(annotation.num_fingers)} fingers grasp the {part} of {obj}"
