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
