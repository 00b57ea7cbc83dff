"""The scene cache: one entry per (hand, object), one loaded object shared by every hand."""

from graspopt.scenecache import get_scene_cache


def test_entries_are_per_hand_but_share_one_loaded_object():
    allegro = get_scene_cache("allegro", "mug")
    panda = get_scene_cache("panda", "mug")
    assert allegro is not panda
    assert allegro.spec.name == "allegro" and panda.spec.name == "panda"
    assert allegro.object is panda.object
    assert get_scene_cache("allegro", "mug") is allegro


def test_a_different_scale_is_a_different_object():
    plain = get_scene_cache("allegro", "mug")
    scaled = get_scene_cache("allegro", "mug", scale=1.2)
    assert scaled.object is not plain.object
