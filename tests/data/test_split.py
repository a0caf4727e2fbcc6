from __future__ import annotations

import pytest

from litevla.data.split import split_episodes

EPISODES = [f"episode_{i:06d}" for i in range(40)]


def test_split_by_episode_is_disjoint_and_near_ratio() -> None:
    split = split_episodes(reversed(EPISODES), val_fraction=0.15, seed=3)
    assert not set(split["train"]) & set(split["val"])
    assert sorted(split["train"] + split["val"]) == EPISODES
    assert len(split["train"]) / len(EPISODES) == pytest.approx(0.85, abs=0.02)


def test_split_is_seeded() -> None:
    assert split_episodes(EPISODES, seed=7) == split_episodes(list(reversed(EPISODES)), seed=7)
    assert split_episodes(EPISODES, seed=7) != split_episodes(EPISODES, seed=8)


def test_small_datasets_keep_both_sides() -> None:
    assert len(split_episodes(EPISODES[:2])["val"]) == 1
    assert split_episodes(EPISODES[:1]) == {"train": EPISODES[:1], "val": []}
    with pytest.raises(ValueError, match="val_fraction"):
        split_episodes(EPISODES, val_fraction=1.0)


def test_split_frames_are_that_splits_rows_only_and_the_same_every_call(tmp_path) -> None:
    import numpy as np
    import pandas as pd
    from PIL import Image

    from litevla.data.split import split_frames

    rows = []
    for index, split in enumerate(["train", "val", "val", "train", "val"]):
        Image.fromarray(np.full((4, 4, 3), index, np.uint8)).save(tmp_path / f"{index}.png")
        rows.append({"image": f"{index}.png", "split": split, "instruction": f"task {index}"})
    pd.DataFrame(rows).to_parquet(tmp_path / "samples.parquet")
    frames = split_frames(tmp_path, "val", 2)
    assert len(frames) == 2
    assert {instruction for _, instruction in frames} <= {"task 1", "task 2", "task 4"}
    for image, instruction in frames:
        assert image.shape == (4, 4, 3) and image[0, 0, 0] == int(instruction.split()[1])
    again = split_frames(tmp_path, "val", 2)
    assert [i for _, i in again] == [i for _, i in frames]
    train = split_frames(tmp_path, "train", 5)
    assert sorted(instruction for _, instruction in train) == ["task 0", "task 3"]
