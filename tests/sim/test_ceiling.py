"""The label ceiling: a k-NN oracle on the true target bearing and distance."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from litevla.sim.ceiling import label_ceiling, target_view

CAMERA_HZ = 10.0


def _write(dataset: Path, label_of_bearing: bool, seed: int = 0) -> None:
    """Two episodes turning on the spot 1 m from a target at (1.1, 0): bearing = -yaw."""
    rng = np.random.default_rng(seed)
    rows = []
    for episode, split in (("episode_000000", "train"), ("episode_000001", "val")):
        yaws = rng.uniform(-0.5, 0.5, 200)
        meta = {
            "camera_hz": CAMERA_HZ,
            "target": {"x": 1.1, "y": 0.0, "radius": 0.1},
            "trajectory": [[0.0, 0.0, yaw] for yaw in yaws],
        }
        (dataset / "episodes" / episode).mkdir(parents=True)
        (dataset / "episodes" / episode / "meta.json").write_text(json.dumps(meta))
        for tick, yaw in enumerate(yaws):
            left = -yaw > 0.1 if label_of_bearing else rng.random() < 0.5
            rows.append(
                {
                    "episode": episode,
                    "stamp_ns": round(tick / CAMERA_HZ * 1e9) + int(rng.integers(-3, 3) * 1e6),
                    "verb": "turn_left" if left else "forward",
                    "speed": 0.25 if left else 0.2,
                    "split": split,
                }
            )
    pd.DataFrame(rows).to_parquet(dataset / "samples.parquet")


def test_the_view_reads_bearing_and_distance_from_the_pose_at_each_frame_stamp(
    tmp_path: Path,
) -> None:
    _write(tmp_path, label_of_bearing=True)
    view = target_view(tmp_path)
    yaws = json.loads((tmp_path / "episodes/episode_000000/meta.json").read_text())["trajectory"]
    first = view[view["episode"] == "episode_000000"]
    np.testing.assert_allclose(first["bearing"], [-yaw for _, _, yaw in yaws], atol=1e-9)
    np.testing.assert_allclose(view["distance"], 1.0)


def test_labels_that_follow_the_bearing_reach_the_ceiling(tmp_path: Path) -> None:
    _write(tmp_path, label_of_bearing=True)
    assert label_ceiling(tmp_path) >= 0.97


def test_labels_the_frame_cannot_show_stay_near_chance(tmp_path: Path) -> None:
    _write(tmp_path, label_of_bearing=False)
    assert label_ceiling(tmp_path) <= 0.65


def test_a_recording_without_poses_is_refused(tmp_path: Path) -> None:
    _write(tmp_path, label_of_bearing=True)
    meta = tmp_path / "episodes/episode_000001/meta.json"
    meta.write_text(json.dumps({**json.loads(meta.read_text()), "trajectory": []}))
    with pytest.raises(ValueError, match=r"episode_000001: meta\.json has no trajectory"):
        label_ceiling(tmp_path)
