from __future__ import annotations

import json

from litevla.data.card import write_card
from litevla.data.prepare import PrepareConfig, prepare_dataset


def test_card_counts_classes_splits_and_environment(record_episode) -> None:
    turns = [(0.0, 0.5)] * 4 + [(0.0, -0.5)] * 4 + [(0.0, 0.0)] * 2
    for number in range(6):
        root = record_episode(number, turns if number % 2 else [(0.2, 0.0)] * 10).parents[1]
    prepare_dataset(root, PrepareConfig(frame_shape=(48, 64), split_seed=1))
    path = write_card(root)
    card = json.loads((root / "card.json").read_text())

    assert card["samples"] == 60 and card["episodes"] == 6
    assert card["per_class"] == {"forward": 30, "stop": 6, "turn_left": 12, "turn_right": 12}
    assert sum(card["per_split"]["samples"].values()) == 60
    assert card["per_split"]["episodes"] == {"train": 5, "val": 1}
    per_class_split = card["per_class_per_split"]
    assert sum(row.get("val", 0) for row in per_class_split.values()) == 10
    assert sum(per_class_split["forward"].values()) == 30
    assert card["episode_duration_s"]["mean"] == 0.9
    assert card["speed"]["linear_mps"]["max"] == 0.2
    assert sum(card["speed"]["angular_radps"]["histogram"]["counts"]) == 60
    assert card["sources"] == {"sim": 6}
    assert card["environment"]["seed"]["distinct"] == 6
    assert card["environment"]["arena"]["values"] == ['"default"']
    assert "No samples of: backward." in card["known_limits"]

    markdown = path.read_text()
    assert path.name == "card.md"
    assert "| turn_right |" in markdown
    assert "scripted teleoperator" in markdown
    assert card["samples_sha256"] in markdown


def test_card_says_how_many_episodes_came_with_their_side(record_episode) -> None:
    for number in range(4):
        episode = record_episode(number)
    root = episode.parents[1]
    meta_path = episode / "meta.json"
    meta_path.write_text(json.dumps({**json.loads(meta_path.read_text()), "split": "val"}))
    prepare_dataset(root, PrepareConfig(frame_shape=(48, 64)))
    path = write_card(root)
    card = json.loads((root / "card.json").read_text())
    assert card["split"]["fixed_at_recording"] == 1
    assert "1 of them came with their side fixed at recording" in path.read_text()
    meta_path.write_text(
        json.dumps({k: v for k, v in json.loads(meta_path.read_text()).items() if k != "split"})
    )
    prepare_dataset(root, PrepareConfig(frame_shape=(48, 64)))
    assert "fixed at recording" not in write_card(root).read_text()
