"""The acceptance rule shared by synthesis and refinement, on hand-made measurements."""

from graspopt import acceptance
from graspopt.acceptance import AcceptanceConfig
from graspopt.record import ANY_PART

HELD = {"penetration_cm": 0.02, "fc_residual": 0.05, "epsilon": 0.0,
        "contacts": {"thumb": "handle", "index": "handle"}}


def test_a_small_residual_is_enough_by_default_even_at_zero_epsilon():
    assert acceptance.check(HELD, AcceptanceConfig(), num_fingers=4) is None


def test_min_epsilon_asks_for_force_closure_proper():
    strict = AcceptanceConfig(min_epsilon=0.0)
    rejection = acceptance.check(HELD, strict, num_fingers=4)
    assert rejection.key == "not_force_closure" and "epsilon 0.0000 <= 0" in str(rejection)
    assert acceptance.check({**HELD, "epsilon": 0.004}, strict, num_fingers=4) is None
    assert acceptance.check({**HELD, "epsilon": 0.004}, AcceptanceConfig(min_epsilon=0.01), num_fingers=4).key \
        == "not_force_closure"


def test_penetration_is_tested_first_and_the_part_after_closure():
    deep = {**HELD, "penetration_cm": 0.2}
    assert acceptance.check(deep, AcceptanceConfig(min_epsilon=0.0), num_fingers=4).key == "penetrating"
    assert acceptance.check(HELD, AcceptanceConfig(), num_fingers=4, part="body").key == "off_part"
    assert acceptance.check(HELD, AcceptanceConfig(), num_fingers=4, contacts={"middle": "handle"}).key \
        == "wrong_contacts"


def test_a_finger_asked_on_any_part_must_touch_the_object_somewhere():
    assert acceptance.check(HELD, AcceptanceConfig(), num_fingers=4, contacts={"thumb": ANY_PART}) is None
    rejection = acceptance.check(HELD, AcceptanceConfig(), num_fingers=4, contacts={"thumb": ANY_PART, "middle": ANY_PART})
    assert rejection.key == "wrong_contacts" and str(rejection) == "missing contacts middle:any part"


def test_a_finger_the_instruction_keeps_off_must_not_touch():
    assert acceptance.check(HELD, AcceptanceConfig(), num_fingers=4, idle_fingers=("middle",)) is None
    rejection = acceptance.check(HELD, AcceptanceConfig(), num_fingers=4, idle_fingers=("middle", "index"))
    assert rejection.key == "wrong_contacts" and str(rejection) == "index touching, asked not to"


def test_an_excluded_part_may_not_be_touched_by_any_link_even_in_passing():
    # The thumb holds the handle most but grazes the body; the palm rests on the rim.
    grazing = {**HELD, "contact_details": [{"finger": "thumb", "part": "handle"}, {"finger": "thumb", "part": "body"},
                                           {"finger": "palm", "part": "rim"}]}
    assert acceptance.check(grazing, AcceptanceConfig(), num_fingers=4, excluded_parts=("lid",)) is None
    rejection = acceptance.check(grazing, AcceptanceConfig(), num_fingers=4, excluded_parts=("body",))
    assert rejection.key == "off_part" and str(rejection) == "touches the body, asked to keep off"
    rejection = acceptance.check(grazing, AcceptanceConfig(), num_fingers=4, contacts={"thumb": ANY_PART},
                                 excluded_parts=("rim", "body"))
    assert str(rejection) == "touches the body, rim, asked to keep off"


def test_a_mid_level_instruction_naming_several_parts_lets_each_finger_hold_one_of_them():
    # HELD: thumb and index on the handle. Asked "by the body and the handle": accepted.
    assert acceptance.check(HELD, AcceptanceConfig(), num_fingers=4, part="handle", other_parts=("body",)) is None
    rejection = acceptance.check(HELD, AcceptanceConfig(), num_fingers=4, part="body", other_parts=("rim",))
    assert rejection.key == "off_part" and "not only the body or rim" in str(rejection)
    # The first part asked for must be held (some finger touches it most), even when the others hold.
    rejection = acceptance.check(HELD, AcceptanceConfig(), num_fingers=4, part="body", other_parts=("handle",))
    assert rejection.key == "off_part" and "no finger holds the body" in str(rejection)
    grazing = {**HELD, "contact_details": [{"finger": "thumb", "part": "handle"}, {"finger": "thumb", "part": "body"}]}
    assert acceptance.check(grazing, AcceptanceConfig(), num_fingers=4, part="body", other_parts=("handle",)).key \
        == "off_part"  # grazing the body is not holding it
    holding = {**HELD, "contacts": {"thumb": "body", "index": "handle"}}
    assert acceptance.check(holding, AcceptanceConfig(), num_fingers=4, part="body", other_parts=("handle",)) is None
