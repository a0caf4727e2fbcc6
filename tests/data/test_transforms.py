from __future__ import annotations

import numpy as np
import pytest

from litevla.actions import Action
from litevla.data.transforms import hflip, normalize, random_hflip, resize

LEFT = (Action("turn_left", 0.5, 1.0),)


def asymmetric_image() -> np.ndarray:
    return np.random.default_rng(0).integers(0, 256, (6, 8, 3), dtype=np.uint8)


def test_flip_twice_is_identity() -> None:
    image = asymmetric_image()
    twice, action = hflip(*hflip(image, LEFT))
    assert np.array_equal(twice, image)
    assert action == LEFT


def test_flip_mirrors_image_and_turn() -> None:
    image = asymmetric_image()
    flipped, action = hflip(image, LEFT)
    assert action == (Action("turn_right", 0.5, 1.0),)
    assert np.array_equal(flipped[:, 0], image[:, -1])
    assert not np.array_equal(flipped, image)


@pytest.mark.parametrize("action", [Action("forward", 0.2, 3.0), Action("stop")])
def test_flip_keeps_straight_actions(action: Action) -> None:
    assert hflip(asymmetric_image(), (action,))[1] == (action,)


def test_flip_mirrors_every_action_of_a_plan() -> None:
    plan = (Action("turn_right", 0.2, 0.5), Action("forward", 0.2, 1.0), *LEFT)
    mirrored = (
        Action("turn_left", 0.2, 0.5),
        Action("forward", 0.2, 1.0),
        Action("turn_right", 0.5, 1.0),
    )
    assert hflip(asymmetric_image(), plan)[1] == mirrored


def test_random_hflip_flips_image_and_label_together() -> None:
    image = asymmetric_image()
    rng = np.random.default_rng(1)
    outcomes = [random_hflip(image, LEFT, rng) for _ in range(50)]
    for out_image, out_action in outcomes:
        assert np.array_equal(out_image, image) == (out_action == LEFT)
    assert {plan[0].verb for _, plan in outcomes} == {"turn_left", "turn_right"}


def test_normalize_with_siglips_statistics_maps_to_unit_range() -> None:
    image = np.array([[[0, 255, 0]]], dtype=np.uint8)
    out = normalize(image, (0.5, 0.5, 0.5), (0.5, 0.5, 0.5))
    assert out.dtype == np.float32
    assert out.tolist() == [[[-1.0, 1.0, -1.0]]]


def test_resize_to_height_width() -> None:
    image = np.zeros((48, 64, 3), dtype=np.uint8)
    assert resize(image, (32, 40)).shape == (32, 40, 3)
    assert resize(image).shape == (224, 224, 3)
    assert resize(image, (48, 64)) is image
