"""Reading grasp instructions back: hand, part, per-finger contacts and level, from the shared lexicon."""

import json
import random
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml

from graspopt import hands as hand_registry
from graspopt import objects
from graspopt.annotate import hand_phrases
from graspopt.dataset import load_conversations, load_records, read_objects
from graspopt.record import ANY_PART, PALM
from llm_frontend.instruction import InstructionError, ParsedInstruction, parse_instruction

DATASET = Path(__file__).parents[1] / "data" / "multigraspset_mini"
PARAPHRASES = yaml.safe_load((Path(__file__).parent / "fixtures" / "paraphrases.yaml").read_text())
HANDS = {name: hand_registry.load_hand_spec(name) for name in hand_registry.list_hands()}
PARTS = {entry["name"]: tuple(entry["parts"]) for entry in objects.category_info()}


def parse(text: str, category: str = "mug", hands=HANDS) -> ParsedInstruction:
    """Parse `text` as an instruction about an object of `category` (its library part names)."""
    return parse_instruction(text, hands=hands, part_names=PARTS[category], category=category)


# ----------------------------------------------------------------------------- the hand


def test_the_brief_example_names_hand_part_and_contacts():
    parsed = parse("use the Allegro hand to grasp the mug by its handle with thumb and index finger")
    assert parsed == ParsedInstruction(hand="allegro", part="handle", contacts={"thumb": "handle", "index": "handle"},
                                       parts_mentioned=("handle",), level="high")


@pytest.mark.parametrize("words, hand", [
    ("Allegro", "allegro"), ("the allegro hand", "allegro"), ("an Allegro robot hand", "allegro"),
    ("Shadow Dexterous Hand", "shadow"), ("the shadow", "shadow"),
    ("Franka gripper", "panda"), ("panda", "panda"), ("the Franka Emika Panda gripper", "panda"),
    ("BarrettHand", "barrett"), ("Barrett", "barrett"), ("the Barrett gripper", "barrett"),
    ("Kinova Jaco", "jaco"), ("jaco", "jaco"), ("the JACO-gripper", "jaco"),
])
def test_every_hand_is_found_by_its_synonyms(words, hand):
    assert parse(f"Pick up the mug with {words}.").hand == hand


@pytest.mark.parametrize("hand", sorted(HANDS))
def test_every_lexicon_phrase_of_a_hand_names_it(hand):
    for phrase in hand_phrases(hand):
        assert parse(f"How should {phrase} hold the mug?").hand == hand, phrase


def test_no_hand_named_gives_none():
    assert parse("Grasp the mug by the handle.").hand is None


def test_the_word_tables_are_built_once_per_hand_set_and_object_and_never_mixed():
    from llm_frontend import lexicon

    assert lexicon.hand_tables(HANDS) is lexicon.hand_tables(dict(HANDS))  # keyed on names and fingers
    panda_only = {"panda": HANDS["panda"]}
    assert lexicon.hand_tables(panda_only) is not lexicon.hand_tables(HANDS)
    assert lexicon.object_lexicons(list(PARTS["mug"]), "mug") is lexicon.object_lexicons(PARTS["mug"], "mug")
    # A table built for one hand set does not answer for another: the thumb is a finger of the
    # Allegro, a word the Panda's hand set still knows but cannot place.
    assert parse("Allegro: thumb on the handle").contacts == {"thumb": "handle"}
    with pytest.raises(InstructionError, match="panda hand does not have"):
        parse("Panda: thumb on the handle", hands=panda_only)
    assert parse("Allegro: thumb on the handle").contacts == {"thumb": "handle"}
    assert parse("grasp the cap", category="bottle").part == "cap"  # another object, other parts
    assert parse("grasp the handle", category="mug").part == "handle"


def test_two_different_hands_are_an_error_naming_both():
    with pytest.raises(InstructionError, match="allegro and panda"):
        parse("Use the Allegro hand or the Franka gripper to grasp the mug.")


def test_one_hand_named_twice_is_fine():
    assert parse("With the Jaco gripper (a Kinova Jaco hand), grasp the mug.").hand == "jaco"


# ----------------------------------------------------------------------------- parts (mid level)


@pytest.mark.parametrize("category, text, part", [
    ("mug", "Use the Allegro to grab the mug by its loop.", "handle"),
    ("mug", "Hold the coffee mug at the lip.", "rim"),
    ("bowl", "Grasp the bowl by the edge.", "rim"),
    ("pot", "Take the pot by its loop handle.", "handle"),
    ("pot", "Lift the stock pot by the top.", "lid"),
    ("teapot", "Hold the tea pot by its loop.", "handle"),
    ("hammer", "Hold the hammer by its grip.", "grip"),  # a hammer's grip is a part, not its handle
    ("wine_glass", "Hold the wine glass by its bowl.", "bowl"),
])
def test_mid_level_part_synonyms_give_the_canonical_part(category, text, part):
    parsed = parse(text, category)
    assert (parsed.part, parsed.level) == (part, "mid")


def test_the_longest_phrase_wins():
    parsed = parse("Grasp the pot by the lid knob.", "pot")
    assert parsed.parts_mentioned == ("knob",)
    assert parse("Grasp the pot by the loop handle.", "pot").parts_mentioned == ("handle",)


def test_parts_mentioned_lists_each_part_once_in_text_order():
    parsed = parse("Grasp the mug by its lip and body, then by the handles or the rim.")
    assert parsed.parts_mentioned == ("rim", "body", "handle")
    assert parsed.part == "rim"  # the first one named


def test_matching_ignores_case_punctuation_hyphens_and_plurals():
    parsed = parse("USE THE ALLEGRO-HAND!!! Thumb & index-finger... on the HANDLES, please.")
    assert parsed == ParsedInstruction("allegro", "handle", {"thumb": "handle", "index": "handle"}, ("handle",), "high")


@pytest.mark.parametrize("text", ["Grasp the mug at the brim.", "Hold the trimmed mug.", "Grab the handlebar mug.",
                                  "Move the basement mug with the thumbnail."])
def test_only_whole_words_match(text):
    parsed = parse(text)
    assert (parsed.part, parsed.contacts, parsed.level) == (None, {}, "low")


def test_part_words_used_as_verbs_are_not_parts():
    assert parse("Grip the mug by its rim and handle it gently.").parts_mentioned == ("rim",)


def test_the_objects_own_name_hides_its_part_words():
    assert parse("Pick up the cup with a handle using the Shadow hand.").part is None


def test_without_a_category_only_generic_synonyms_apply():
    parsed = parse_instruction("Grab it by the lip.", hands=HANDS, part_names=PARTS["mug"], category=None)
    assert parsed.parts_mentioned == ("rim",)
    with pytest.raises(InstructionError, match="the object has no part 'loop'; its parts are: body, rim, base, handle"):
        parse_instruction("Grab it by the loop or the lip.", hands=HANDS, part_names=PARTS["mug"], category=None)


# ----------------------------------------------------------------------------- fingers (high level)


def test_the_high_level_training_sentence_is_read_back():
    parsed = parse("Put the thumb and fourth finger on the loop handle and the pointer finger and long finger on "
                   "the top, then get hold of the pot with the Allegro.", "pot")
    assert parsed.hand == "allegro" and parsed.level == "high"
    assert parsed.contacts == {"thumb": "handle", "index": "lid", "middle": "lid", "ring": "handle"}
    assert parsed.parts_mentioned == ("handle", "lid")


@pytest.mark.parametrize("text", [
    "Allegro: thumb and index finger on the handle, middle finger on the body.",
    "With the Allegro, the handle held by the thumb and index finger and the body by the middle finger.",
    "Allegro hand, so that the thumb touches the handle, the index finger rests on the handle and the middle "
    "finger contacts the body.",
    "Allegro: thumb on handle, index finger on handle, middle finger on body.",
])
def test_fingers_go_to_the_part_their_phrase_ties_them_to(text):
    assert parse(text).contacts == {"thumb": "handle", "index": "handle", "middle": "body"}


def test_fingers_named_with_a_single_part_all_go_to_it():
    assert parse("The rim, please. Shadow hand, thumb and little finger.").contacts == {"thumb": "rim", "little": "rim"}
    assert parse("Three fingers on the rim (thumb, index finger and middle finger), Allegro.").contacts == {
        "thumb": "rim", "index": "rim", "middle": "rim"}


def test_a_shared_finger_noun_names_every_finger_of_the_list():
    text = "Shadow: thumb, index and middle fingers on the handle, ring and little finger on the body."
    assert parse(text).contacts == {"thumb": "handle", "index": "handle", "middle": "handle",
                                    "ring": "body", "little": "body"}


def test_a_finger_the_hand_lacks_is_an_error_naming_its_fingers():
    with pytest.raises(InstructionError, match="little finger.*allegro.*index, middle, ring, thumb"):
        parse("Use the Allegro hand with the little finger on the rim.")
    with pytest.raises(InstructionError, match="barrett.*finger_1, finger_2, finger_3"):
        parse("Barrett hand, thumb on the handle.")


def test_one_finger_on_two_parts_is_an_error():
    with pytest.raises(InstructionError, match="thumb on both the handle and the rim"):
        parse("Allegro: the thumb on the handle and the thumb on the rim.")


@pytest.mark.parametrize("second", ["finger 2", "second finger", "finger_2", "finger2", "Finger-2"])
def test_barrett_fingers_are_numbered(second):
    parsed = parse(f"BarrettHand: first finger on the body, {second} and finger 3 on the handle.")
    assert parsed.contacts == {"finger_1": "body", "finger_2": "handle", "finger_3": "handle"}


def test_numbered_fingers_share_their_noun():
    assert parse("Jaco: first and second fingers on the rim, third finger on the base.").contacts == {
        "finger_1": "rim", "finger_2": "rim", "finger_3": "base"}


@pytest.mark.parametrize("left, right", [("left pad", "right jaw"), ("left finger", "right pad"),
                                         ("Left Jaw", "right finger")])
def test_panda_fingers_are_pads_or_jaws(left, right):
    parsed = parse(f"Franka gripper: {left} on the rim, {right} on the body.")
    assert parsed.contacts == {"left": "rim", "right": "body"}


def test_a_gripper_jaw_is_not_a_wrench_jaw():
    parsed = parse("Panda: the left and right jaws on the jaw of the wrench.", "wrench")
    assert parsed.contacts == {"left": "jaw", "right": "jaw"} and parsed.parts_mentioned == ("jaw",)


def test_the_palm_may_be_placed_too():
    assert parse("Shadow hand: palm against the body, thumb on the handle.").contacts == {
        "palm": "body", "thumb": "handle"}


def test_without_a_hand_fingers_resolve_when_every_hand_agrees():
    assert parse("Thumb and index finger on the handle.").contacts == {"thumb": "handle", "index": "handle"}
    assert parse("Finger 1 on the rim, left pad on the base.").contacts == {"finger_1": "rim", "left": "base"}


def test_without_a_hand_an_ambiguous_finger_leaves_contacts_empty():
    # A hand whose "pointer" finger is also how the Allegro's index finger is called.
    stub = SimpleNamespace(fingers={"pointer": (), "thumb": ()})  # the parser reads only `fingers`
    hands = {"allegro": HANDS["allegro"], "stub": stub}
    parsed = parse("Thumb and pointer finger on the handle.", hands=hands)
    assert (parsed.contacts, parsed.part, parsed.level) == ({}, "handle", "mid")
    assert parse("Stub hand: thumb and pointer finger on the handle.", hands=hands).contacts == {
        "thumb": "handle", "pointer": "handle"}


@pytest.mark.parametrize("text, contacts", [
    ("Grasp the mug with the Allegro using thumb and index finger.", {"thumb": ANY_PART, "index": ANY_PART}),
    ("With the Shadow hand take the mug using only the thumb, index and middle fingers",
     {"thumb": ANY_PART, "index": ANY_PART, "middle": ANY_PART}),
    ("Shadow hand: pinch it between thumb and ring finger", {"thumb": ANY_PART, "ring": ANY_PART}),
])
def test_fingers_named_without_any_part_must_touch_on_any_part(text, contacts):
    parsed = parse(text)
    assert (parsed.contacts, parsed.part, parsed.level) == (contacts, None, "high")


def test_fingers_named_without_a_part_on_an_object_without_parts_must_touch_it():
    parsed = parse_instruction("Use the Allegro: thumb and middle finger only", hands=HANDS, part_names=("body",),
                               category=None)
    assert parsed.contacts == {"thumb": ANY_PART, "middle": ANY_PART}


def test_fingers_go_on_any_part_only_when_no_part_is_asked_for():
    # Two parts asked for and no cue tying the fingers to one: they are not placed at all.
    assert parse("Hold the body and the rim. Use the Allegro, thumb and index.").contacts == {}
    # A finger kept off a part is not asked to touch anywhere else.
    assert parse("Never let the thumb touch the rim, Allegro hand.").contacts == {}
    # A finger ruled out is not placed.
    assert parse("Grasp the mug with the Allegro, not with the index finger.").contacts == {}


@pytest.mark.parametrize("text, contacts", [
    ("Barrett hand: fingers 1 and 2 on the body", {"finger_1": "body", "finger_2": "body"}),
    ("Jaco: fingers one, two and three on the rim", {"finger_1": "rim", "finger_2": "rim", "finger_3": "rim"}),
    ("Barrett: finger one on the handle, finger 3 on the body", {"finger_1": "handle", "finger_3": "body"}),
    ("With the Barrett, grab it using fingers 1 and 3", {"finger_1": ANY_PART, "finger_3": ANY_PART}),
])
def test_numbered_fingers_may_share_one_noun_and_be_spelt_as_words(text, contacts):
    assert parse(text).contacts == contacts


@pytest.mark.parametrize("text, contacts", [
    ("Use Allegro to grasp the mug, thumb touching the handle and the other fingers on the body",
     {"thumb": "handle", "index": "body", "middle": "body", "ring": "body"}),
    ("Barrett: finger three on the handle, the other two on the body",
     {"finger_1": "body", "finger_2": "body", "finger_3": "handle"}),
    ("Shadow: index and thumb on the handle, remaining fingers around the body",
     {"thumb": "handle", "index": "handle", "middle": "body", "ring": "body", "little": "body"}),
    ("Allegro: let the thumb rest on the rim, the rest of the fingers on the body",
     {"thumb": "rim", "index": "body", "middle": "body", "ring": "body"}),
])
def test_the_other_fingers_go_where_the_instruction_puts_them(text, contacts):
    assert parse(text).contacts == contacts


def test_the_other_fingers_leave_out_a_finger_ruled_out():
    parsed = parse("Shadow: thumb on the handle, the other fingers on the body, but not the little finger")
    assert parsed.contacts == {"thumb": "handle", "index": "body", "middle": "body", "ring": "body"}
    assert parsed.idle_fingers == ("little",)


def test_the_other_fingers_need_a_hand_and_a_finger_named_first():
    # No hand named: which fingers are "the others" is unknown, so only the thumb is placed.
    assert parse("Grasp it with the thumb on the handle and the other fingers on the body.").contacts == {"thumb": "handle"}
    assert parse("Allegro, the other fingers on the body").contacts == {}  # others of none: not the whole hand
    assert parse("Allegro: hold the handle from the other side").contacts == {}


@pytest.mark.parametrize("joiner", ["&", "+"])
def test_symbols_for_and_join_a_list(joiner):
    assert parse(f"Allegro hand; handle; thumb {joiner} index").contacts == {"thumb": "handle", "index": "handle"}


@pytest.mark.parametrize("text, part, excluded, contacts", [
    ("Shadow hand: pick it up by the handle, keep your fingers off the rim", "handle", ("rim",), {}),
    ("Allegro: hold the body, keep the thumb off the rim", "body", ("rim",), {}),
    ("Allegro: thumb and index, hands off the handle", None, ("handle",), {"thumb": ANY_PART, "index": ANY_PART}),
    # "off" alone excludes nothing: the table is not a part, and the handle is asked for.
    ("Allegro: lift the mug off the table by its handle", "handle", (), {}),
])
def test_fingers_kept_off_a_part_exclude_it(text, part, excluded, contacts):
    parsed = parse(text)
    assert (parsed.part, parsed.excluded_parts, parsed.contacts) == (part, excluded, contacts)


@pytest.mark.parametrize("text, idle, contacts", [
    ("Shadow hand: grasp the mug but not with the thumb", ("thumb",), {}),
    ("Shadow hand, without the little finger, hold the body", ("little",), {}),
    ("Allegro: do not use the thumb, hold the body", ("thumb",), {}),
    ("Allegro: thumb and index only", ("middle", "ring"), {"thumb": ANY_PART, "index": ANY_PART}),
    ("use only the thumb and middle finger of the allegro hand", ("index", "ring"), {"thumb": ANY_PART, "middle": ANY_PART}),
    ("Allegro: pinch the handle with thumb and index finger alone", ("middle", "ring"),
     {"thumb": "handle", "index": "handle"}),
    # A finger kept off a part keeps the hand off the part, not the finger off the object.
    ("Allegro: never put the thumb on the rim", (), {}),
    ("Allegro: keep the thumb off the rim", (), {}),
    ("Allegro: grasp the handle only", (), {}),
])
def test_fingers_ruled_out_or_left_out_by_only_must_not_touch(text, idle, contacts):
    parsed = parse(text)
    assert (parsed.idle_fingers, parsed.contacts) == (idle, contacts)


@pytest.mark.parametrize("text, idle, excluded, contacts", [
    # Ruled out by what follows the finger or part, when nothing else follows in the clause ...
    ("Allegro: thumb on the handle, the index finger should not touch", ("index",), (), {"thumb": "handle"}),
    ("Allegro: thumb on the handle; index and middle excluded", ("index", "middle"), (), {"thumb": "handle"}),
    ("Allegro: thumb on the handle, the others stay away", ("index", "middle", "ring"), (), {"thumb": "handle"}),
    ("Hold the mug by the body; the handle must not be touched", (), ("handle",), {}),
    # ... a singular verb after "and" takes the last part only ...
    ("Hold the mug by the body and the handle is off limits", (), ("handle",), {}),
    # ... and a finger or part after the cue leaves it to the cues before a mention.
    ("Allegro: the index finger, not the thumb, on the body", ("thumb",), (), {"index": "body"}),
    ("Allegro: the thumb must not touch the rim, hold the body", (), ("rim",), {"thumb": "body"}),
    # A bare "not" rules out only touching: nothing is said about touching an unimportant handle.
    ("Allegro: the handle is not important, grab the body", (), (), {}),
    ("Hold the mug by the body and the handle is not to be touched", (), ("handle",), {}),
    # Words that also say where a part goes rule out fingers only, and only at the clause's end.
    ("Allegro: take the handle off the hook with thumb and index", (), (), {"thumb": "handle", "index": "handle"}),
    ("Allegro: hold the mug, handle out", (), (), {}),
    ("Allegro: hold the handle with the index and thumb free to move", (), (), {"thumb": "handle", "index": "handle"}),
    ("Barrett: finger 3 stays off the object, grab the can", ("finger_3",), (), {}),
])
def test_a_finger_or_part_ruled_out_after_it_is_not_used(text, idle, excluded, contacts):
    parsed = parse(text)
    assert (parsed.idle_fingers, parsed.excluded_parts, parsed.contacts) == (idle, excluded, contacts)


@pytest.mark.parametrize("text, noted", [
    ("Grasp the mug by the hanlde", "'hanlde' was not understood and is ignored; if you meant 'handle'"),
    ("Allegro: thunb and index on the rim", "if you meant 'thumb'"),
    # Ordinary words one letter from a part or finger noun, and inflections, are not misspellings.
    ("Bring the mug, held by the handle, with the thumbs", None),
    ("Use the new hand to hold the mug by the body", None),  # "hand" lacks two letters of "handle": a word
    # One-letter changes that are not slips of the fingers make ordinary words, not typos.
    ("Slide the thumb under the handle of a mug this size; look at its pointed rim", None),
    ("Grasp the pink mug with both hands, a left handed grasp on the handle", None),
    ("Allegro: thunb and index on the rim", "if you meant 'thumb'"),  # n is next to m
    ("Jaco: grasp the mug by the boddy", "if you meant 'body'"),  # a doubled letter
    ("The handled mug: grip the handles", None),
])
def test_a_misspelt_part_or_finger_noun_is_noted_not_silently_dropped(text, noted):
    notes = parse(text).notes
    assert (any(noted in note for note in notes) if noted else notes == ()), notes


def test_a_count_of_fingers_is_all_of_them_only_when_it_is_the_hands_count():
    assert parse("Jaco: three fingers on the body").contacts == {f"finger_{i}": "body" for i in (1, 2, 3)}
    short = parse("Shadow: three fingers on the body")
    assert short.contacts == {} and any("does not say which fingers" in note for note in short.notes)


def test_grip_is_a_grasp_after_an_article_or_a_kind_of_grasp_and_a_part_otherwise():
    assert parse("Use a power grip on the body").parts_mentioned == ("body",)
    assert parse("Grasp the mug by its grip").part == "handle"
    assert parse("Hold the hammer by the rubber grip", "hammer").part == "grip"


def test_the_summary_says_what_was_read():
    assert parse("use the Allegro hand to grasp the mug with thumb and middle finger, not the handle").summary() == (
        "high level: allegro hand; thumb on any part, middle on any part; keep off the handle")
    assert parse("Hold the mug by its handle with the Barrett hand.").summary() == "mid level: barrett hand; part handle"


# ----------------------------------------------------------------------------- beyond the templates


def test_the_paraphrase_set_is_large_and_apart_from_the_templates():
    from graspopt import conversation

    source = Path(conversation.__file__).read_text().lower()
    assert len(PARAPHRASES) >= 40
    assert not [case["text"] for case in PARAPHRASES if case["text"].lower() in source]


@pytest.mark.parametrize("case", PARAPHRASES, ids=[case["text"][:60] for case in PARAPHRASES])
def test_hand_written_paraphrases_are_read_as_meant(case):
    def run():
        return parse_instruction(case["text"], hands=HANDS, part_names=PARTS[case["object"]], category=case["object"],
                                 explicit_hand=case.get("explicit_hand"))

    if "error" in case:
        with pytest.raises(InstructionError) as excinfo:
            run()
        assert case["error"] in str(excinfo.value)
        return
    parsed = run()
    assert (parsed.hand, parsed.part, parsed.contacts, list(parsed.excluded_parts)) == (
        case.get("hand"), case.get("part"), case.get("contacts", {}), case.get("excluded", []))
    assert list(parsed.idle_fingers) == case.get("idle", [])
    if "note" in case:
        assert any(case["note"] in note for note in parsed.notes), parsed.notes


def test_a_misspelt_hand_is_an_error_unless_the_hand_is_given_explicitly():
    with pytest.raises(InstructionError, match="unknown hand 'alegro' in the instruction: did you mean allegro?"):
        parse("Use the Alegro hand to grab the mug by its handle.")
    parsed = parse_instruction("Use the Alegro hand to grab the mug by its handle.", hands=HANDS,
                               part_names=PARTS["mug"], category="mug", explicit_hand="allegro")
    assert (parsed.hand, parsed.part) == (None, "handle")


def test_an_explicit_hand_that_is_not_one_of_the_hands_is_refused_not_looked_up():
    with pytest.raises(InstructionError, match="unknown hand 'robotiq'"):
        parse_instruction("grasp the mug with thumb and index finger", hands=HANDS, part_names=PARTS["mug"],
                          category="mug", explicit_hand="robotiq")


def test_a_misspelling_of_the_hand_that_is_also_named_correctly_is_harmless():
    assert parse("Allegro hand (the alegro): grasp the mug.").hand == "allegro"


@pytest.mark.parametrize("word", ["shallow", "shadows", "frank", "jacob", "barrel", "barrette", "panel", "pander",
                                  "allergy", "follow", "handle", "pandas", "gallery", "canada", "legal"])
def test_ordinary_english_words_are_not_hand_typos(word):
    assert parse(f"Grasp the mug by the {word} rim." if word != "handle" else "Grasp the mug by the handle.").hand is None


def test_the_explicit_hand_checks_the_fingers_when_the_text_names_none():
    with pytest.raises(InstructionError, match="little finger.*allegro"):
        parse_instruction("Thumb and little finger on the rim.", hands=HANDS, part_names=PARTS["mug"], category="mug",
                          explicit_hand="allegro")


def test_a_part_the_object_lacks_is_refused_listing_its_parts():
    with pytest.raises(InstructionError, match=r"^the mug has no part 'spout'; its parts are: body, rim, base, handle$"):
        parse("grasp the mug by its spout")


@pytest.mark.parametrize("category, text, part", [
    ("bottle", "grasp the bottle by its lid", "cap"),
    ("teapot", "grasp the teapot by the cap", "lid"),
    ("knife", "grab the knife by its hilt", "handle"),
    ("spatula", "hold the spatula by its shaft", "handle"),
    ("wine_glass", "hold the wine glass by its body", "bowl"),
    ("spray_bottle", "press the spout", "nozzle"),
])
def test_a_near_synonym_the_object_lacks_stands_in_for_its_part_with_a_note(category, text, part):
    parsed = parse(text, category)
    assert parsed.part == part
    assert any(note.endswith(f"read as its {part}") for note in parsed.notes)


def test_a_stand_in_excludes_too_and_is_never_used_against_the_text():
    assert parse("grasp the mug's body, avoid its mouth").excluded_parts == ("rim",)
    parsed = parse("grasp the bottle's cap, not the lid", "bottle")  # the lid is not read as the cap here
    assert parsed.part == "cap" and parsed.excluded_parts == ()
    with pytest.raises(InstructionError, match="the mug has no part 'spout'"):  # no near-synonym on a mug
        parse("grasp the mug by its spout")


def test_every_part_of_the_library_is_recognised_on_every_object():
    """A part noun of any category is either the object's own part or refused on it, never skipped."""
    for category, parts in PARTS.items():
        for other in {p for names in PARTS.values() for p in names} - {category}:  # "the bowl by its bowl"
            text = f"Grasp the {category.replace('_', ' ')} by its {other.replace('_', ' ')}."
            try:
                parsed = parse(text, category)
            except InstructionError as error:
                assert other not in parts and "has no part" in str(error), text
            else:
                assert parsed.part is not None, text


def test_a_point_cloud_without_parts_notes_the_part_instead_of_refusing():
    parsed = parse_instruction("Grasp it by the handle.", hands=HANDS, part_names=(), category=None)
    assert parsed.part is None and any("has no part 'handle'" in note for note in parsed.notes)


def test_another_language_is_refused_unless_allowed():
    text = "Utilise la main Allegro pour saisir la tasse par l'anse"
    with pytest.raises(InstructionError, match="only the hand was understood.*read in English"):
        parse(text)
    parsed = parse_instruction(text, hands=HANDS, part_names=PARTS["mug"], category="mug", allow_unrecognised=True)
    assert (parsed.hand, parsed.part, parsed.level) == ("allegro", None, "low")
    assert parsed.notes == ("only the hand was understood in this instruction; answering it anyway",)


def test_a_short_english_instruction_is_understood():
    for text in ("grab it", "Pick up the mug.", "Use the Shadow hand.", "Lift the coffee mug with the Barrett hand."):
        parse(text)


def test_excluded_parts_are_never_the_target_nor_a_contact():
    parsed = parse("Allegro: thumb and index finger on the handle, don't let the middle finger touch the rim.")
    assert parsed.contacts == {"thumb": "handle", "index": "handle"}
    assert parsed.excluded_parts == ("rim",) and parsed.part == "handle"  # a finger kept off a part keeps all off
    parsed = parse("Allegro: never put the thumb on the rim; use the body.")
    assert "thumb" not in parsed.contacts and parsed.part == "body"
    parsed = parse("Not by the handle: Shadow hand, thumb and index finger.")  # the fingers still touch, elsewhere
    assert (parsed.part, parsed.contacts, parsed.excluded_parts) == (None, {"thumb": ANY_PART, "index": ANY_PART},
                                                                     ("handle",))


def test_all_the_fingers_places_every_finger_of_the_named_hand_but_those_excepted():
    assert parse("Allegro: all fingers on the body.").contacts == dict.fromkeys(("thumb", "index", "middle", "ring"), "body")
    assert parse("Grab the mug with every finger of the Barrett hand.").contacts == dict.fromkeys(
        ("finger_1", "finger_2", "finger_3"), ANY_PART)
    parsed = parse("Shadow: all fingers but the little finger on the handle.")
    assert set(parsed.contacts) == {"thumb", "index", "middle", "ring"} and parsed.idle_fingers == ("little",)
    assert parsed.excluded_parts == () and parsed.part == "handle"  # the exception rules out a finger, not the part
    assert parse("Grab the mug with all fingers.").contacts == {}  # no hand named: which fingers is unknown
    assert parse("Allegro: thumb on the handle, all the other fingers on the body.").contacts == {
        "thumb": "handle", "index": "body", "middle": "body", "ring": "body"}


def test_a_count_of_fingers_names_none_and_says_so():
    parsed = parse("Grasp the mug with two fingers.")
    assert parsed.contacts == {} and any("does not say which fingers" in note for note in parsed.notes)
    parsed = parse("Barrett: three fingers on the body (finger 1, finger 2 and finger 3).")
    assert len(parsed.contacts) == 3 and parsed.notes == ()


def test_fingers_tied_to_an_excluded_part_are_still_the_fingers_to_use():
    parsed = parse("Grasp the mug with thumb and middle finger, not on the handle.")
    assert parsed.contacts == {"thumb": ANY_PART, "middle": ANY_PART} and parsed.excluded_parts == ("handle",)
    assert parsed.level == "high" and parsed.part is None
    parsed = parse("Shadow hand: thumb and index, not on the handle but on the body.")
    assert parsed.contacts == {"thumb": "body", "index": "body"} and parsed.excluded_parts == ("handle",)


# ----------------------------------------------------------------------------- round trip on training data


@pytest.fixture(scope="module")
def single_round_sample():
    """(row, record, object entry) for 100 random single_round conversations per level, all splits and
    phrasings (the held-out templates included)."""
    rows = [row for row in load_conversations(DATASET) if row["type"] == "single_round"]
    records = {record.record_id: record for record in load_records(DATASET)}
    objects_info = read_objects(DATASET)
    rng = random.Random(0)
    sample = [row for level in ("low", "mid", "high")
              for row in rng.sample([r for r in rows if r["level"] == level], 100)]
    return [(row, records[row["grasp_ids"][0]], objects_info[row["object_id"]]) for row in sample]


def _instruction(row) -> str:
    return next(turn["value"] for turn in row["conversations"] if turn["from"] == "human")


def _agrees(row, record, info) -> bool:
    """Does the parsed instruction say what the conversation was written from?"""
    parsed = parse_instruction(_instruction(row), hands=HANDS, part_names=info["part_names"],
                               category=info["category"])
    if parsed.hand != row["hand"] or parsed.level != row["level"]:
        return False
    if row["level"] == "mid":
        return parsed.part in set(record.contacts.values())
    if row["level"] == "high":  # instructions never place the palm when a finger touches
        return parsed.contacts == {f: p for f, p in record.contacts.items() if f != PALM}
    return True


def test_training_instructions_always_name_the_hand(single_round_sample):
    for row, _, info in single_round_sample:
        parsed = parse_instruction(_instruction(row), hands=HANDS, part_names=info["part_names"],
                                   category=info["category"])
        assert parsed.hand == row["hand"], _instruction(row)


@pytest.mark.parametrize("level", ["low", "mid", "high"])
def test_training_instructions_round_trip(single_round_sample, level):
    rows = [item for item in single_round_sample if item[0]["level"] == level]
    failures = [_instruction(row) for row, record, info in rows if not _agrees(row, record, info)]
    rate = 1 - len(failures) / len(rows)
    assert rate >= 0.98, f"{level}: {rate:.1%} agree; failures: {failures[:5]}"


# ----------------------------------------------------------------------------- through generate


@pytest.mark.slow  # loads the shipped model per case (seconds each when the machine is idle)
@pytest.mark.parametrize("arguments, code, message", [
    (["--instruction", "Use the Alegro hand to pick up the mug."], 2, "error: unknown hand 'alegro' in the instruction: "
                                                                      "did you mean allegro?"),
    (["--instruction", "Use the Alegro hand to pick up the mug.", "--hand", "allegro"], 0, ""),
    (["--instruction", "Utilise la main Allegro pour saisir la tasse par l'anse", "--allow-unrecognised"], 0,
     "warning: only the hand was understood"),
])
def test_generate_refuses_what_the_parser_did_not_understand(tmp_path, capsys, arguments, code, message):
    from llm_frontend import generate

    assert generate.main(["--object", "mug-s0-188d427e", "--quiet", "--out", str(tmp_path / "g.jsonl"),
                          *arguments]) == code
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert (tmp_path / "g.jsonl").exists() == (code == 0)


@pytest.mark.slow
def test_generate_does_not_target_an_excluded_part(tmp_path, capsys):
    from graspopt.record import InstructionTarget, read_records
    from llm_frontend import generate

    out = tmp_path / "g.jsonl"
    assert generate.main(["--object", "mug-s0-188d427e", "--num", "1", "--quiet", "--out", str(out), "--instruction",
                          "Allegro hand: thumb and index on the body, but not on the handle or the spout."]) == 0
    assert "warning: the mug has no part 'spout'; nothing to avoid" in capsys.readouterr().err
    ((_, record),), errors = read_records(out)
    assert not errors and record.hand == "allegro"
    assert record.contacts == {"thumb": "body", "index": "body"}
    assert record.instruction_target == InstructionTarget("body", {"thumb": "body", "index": "body"}, ("handle",))
    assert "instructed_part" not in record.provenance


@pytest.mark.slow  # the shipped model, two refinements and a lift (about 10 s)
def test_generate_refine_brings_fingers_named_without_a_part_into_contact(tmp_path, capsys):
    from graspopt.record import ANY_PART, InstructionTarget, read_records
    from llm_frontend import generate

    out = tmp_path / "g.jsonl"
    assert generate.main(["--object", "mug-s0-188d427e", "--num", "2", "--refine", "--out", str(out),
                          "--instruction", "Use the Allegro hand to grasp the mug with thumb and middle finger."]) == 0
    printed = capsys.readouterr().out
    assert "instruction read as: high level: allegro hand; thumb on any part, middle on any part" in printed
    records = [record for _, record in read_records(out)[0]]
    asked = InstructionTarget(contacts={"thumb": ANY_PART, "middle": ANY_PART})
    assert all(record.instruction_target == asked for record in records)
    best = records[0]
    assert best.metrics["best_of_n"]["outcome"] == "verified", printed
    assert {"thumb", "middle"} <= set(best.contacts)


@pytest.mark.slow  # the shipped model, refinements and a lift (about 20 s)
def test_generate_refine_keeps_a_finger_the_instruction_rules_out_off_the_object(tmp_path, capsys):
    from graspopt.record import read_records
    from llm_frontend import generate

    out = tmp_path / "g.jsonl"
    assert generate.main(["--object", "mug-s0-188d427e", "--refine", "--out", str(out), "--instruction",
                          "Shadow hand: hold the mug by the body, not with the little finger"]) == 0
    printed = capsys.readouterr().out
    assert "instruction read as: mid level: shadow hand; part body; not touching: little" in printed
    records = [record for _, record in read_records(out)[0]]
    assert all(record.instruction_target.idle_fingers == ("little",) for record in records)
    best = records[0]
    assert best.metrics["best_of_n"]["outcome"] == "verified", printed
    assert "little" not in best.contacts and best.contacts


@pytest.mark.slow  # the shipped model, eight refinements and their lifts (about 20 s)
def test_generate_refine_keeps_every_link_off_a_part_the_instruction_excludes(tmp_path, capsys):
    """Before 630c88e three of these eight refined proposals touched the blade, and the grasp
    delivered first was one of them."""
    from llm_frontend import generate

    out = tmp_path / "g.jsonl"
    assert generate.main(["--object", "knife", "--refine", "--fallback", "none", "--out", str(out), "--instruction",
                          "Use the Allegro hand to pick up the knife without touching the blade"]) == 0
    assert "instruction read as: low level: allegro hand; keep off the blade" in capsys.readouterr().out
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    refined = [row for row in rows if row["metrics"]["refine"]["success"]]
    assert len(refined) >= 4 and all(row["instruction_target"]["excluded_parts"] == ["blade"] for row in rows)
    assert all(detail["part"] != "blade" for row in refined for detail in row["contact_details"])


# ----------------------------------------------------------------------------- what is named but not acted on


def test_a_hand_the_instruction_rules_out_is_not_the_hand_it_names():
    assert parse("Not with the Allegro hand but with the Shadow hand, grasp the mug.").hand == "shadow"
    assert parse("Never let the Allegro hand touch the rim.").hand == "allegro"  # a placement, not a refusal
    with pytest.raises(InstructionError, match="says not to use the allegro hand but names no hand"):
        parse("Grasp the mug but do not use the Allegro hand.")
    with pytest.raises(InstructionError, match="--hand allegro, but the instruction says not to use"):
        parse_instruction("Grasp the mug without the Allegro hand.", hands=HANDS, part_names=PARTS["mug"],
                          category="mug", explicit_hand="allegro")
    assert parse_instruction("Grasp the mug but do not use the Allegro hand.", hands=HANDS, part_names=PARTS["mug"],
                             category="mug", explicit_hand="shadow").hand is None


def test_a_cue_spent_on_ruling_a_hand_out_excludes_no_part_and_a_finger_of_it_is_not_the_hand():
    for text in ("Use the Shadow instead of the Allegro to hold the handle.",
                 "Use a Shadow hand rather than the Allegro hand to grasp the handle."):
        parsed = parse(text)
        assert (parsed.hand, parsed.part, parsed.excluded_parts) == ("shadow", "handle", ()), text
    parsed = parse("Grasp the handle, but do not use the Allegro hand's thumb.")
    assert (parsed.hand, parsed.part) == ("allegro", "handle") and "thumb" not in parsed.contacts
    assert parse("Grasp the rim without the Panda gripper's left pad.").hand == "panda"  # any hand's finger names
    with pytest.raises(InstructionError, match="says not to use the allegro hand but names no hand"):
        parse("Any hand but the Allegro: grasp the handle.")


def test_a_hand_no_model_knows_is_noted_and_ordinary_hand_words_are_not():
    parsed = parse("Use the Robotiq gripper to grasp the mug by its handle.")
    assert parsed.hand is None and parsed.part == "handle"
    assert any("'robotiq gripper' is not a hand this model knows" in note for note in parsed.notes)
    # A name with digits is read whole although normalising splits it ("robo2f" -> "robo 2f").
    assert any("'robo 2f hand' is not a hand" in note for note in parse("Use the robo2f hand to grasp the mug.").notes)
    for text in ("Use the robot hand to grasp the mug.", "With your left hand, grab the mug.",
                 "Grab the mug with a two finger gripper.", "Grasp the handle, then hand it over.",
                 "Grab the mug with both hands.", "Grasp the mug at hand."):
        assert not any("not a hand" in note for note in parse(text).notes), text


def test_another_object_named_in_the_text_is_noted_and_loose_names_are_not():
    parsed = parse("Grasp the hammer with the Allegro hand.")
    assert parsed.hand == "allegro"
    assert "the instruction names a hammer, but the object is a mug; grasping the mug" in parsed.notes
    for text, category in (("Can you grasp the mug by its handle?", "mug"), ("Grasp the cup by its handle.", "mug"),
                           ("Grasp the pot by its lid.", "teapot")):
        assert not any("names a" in note for note in parse(text, category).notes), text
    assert parse_instruction("Grasp the hammer by its handle.", hands=HANDS, part_names=("handle", "head"),
                             category=None).notes == ()


def test_the_target_a_record_carries_keeps_every_ask_and_only_the_hands_fingers():
    parsed = parse("Shadow: thumb on the handle, index on the body, not the rim, without the little finger")
    target = parsed.target(HANDS["shadow"].fingers)
    assert (target.part, target.contacts, target.excluded_parts, target.idle_fingers) == (
        "handle", {"thumb": "handle", "index": "body"}, ("rim",), ("little",))
    assert parsed.target(HANDS["allegro"].fingers).idle_fingers == ()  # the Allegro has no little finger
