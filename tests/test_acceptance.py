"""The acceptance rule shared by synthesis and refinement, on hand-made measurements."""

from graspopt import acceptance
from graspopt.acceptance import AcceptanceConfig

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
