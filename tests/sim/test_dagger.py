"""DAgger rounds: states drawn from a policy's drives, the operator recorded from them."""

import json
from pathlib import Path

import pytest

from litevla.sim.dagger import (
    RECOVERY_INDEX,
    Origin,
    RecoveryConfig,
    draw_states,
    other_colour_starts,
    record_recoveries,
    record_round,
    training_arenas,
)
from litevla.sim.evaluate import ConstantPolicy
from litevla.sim.record import RecordConfig, recording_settings
from litevla.sim.robot import Pose, TurtleBotSim
from litevla.sim.world import SimConfig

SMALL = RecordConfig(sim=SimConfig(image_height=48, image_width=64), show_progress=False)


def test_recoveries_start_at_the_given_poses_and_are_training_episodes(tmp_path: Path) -> None:
    starts = []
    for seed in (40, 41):
        with TurtleBotSim(seed, SMALL.sim) as sim:
            x, y, yaw = sim.arena.start_pose
        starts.append((Origin(seed), Pose(x, y, yaw + 1.0)))  # not where the arena's episode starts
    summary = record_recoveries(tmp_path, starts, duration_s=1.0, label_window_s=0.5, config=SMALL)
    assert summary.episodes == 2 and summary.commands == 2 * 30, "commands for 1.0 + 0.5 s"
    names = sorted(path.name for path in (tmp_path / "episodes").iterdir())
    assert names == [f"episode_{RECOVERY_INDEX:06d}", f"episode_{RECOVERY_INDEX + 1:06d}"]
    for (origin, pose), name in zip(starts, names, strict=True):
        seed = origin.seed
        episode = tmp_path / "episodes" / name
        meta = json.loads((episode / "meta.json").read_text())
        assert meta["complete"] is True and meta["seed"] == seed
        assert meta["split"] == "train"
        assert meta["recovery"] == {
            "operator_seed": seed * 1000 + int(name[-6:]),
            "frames_s": 1.0,
            "label_window_s": 0.5,
        }
        assert meta["start_pose"] == [pose.x, pose.y, pose.yaw]
        frames = [json.loads(line) for line in (episode / "frames.jsonl").read_text().splitlines()]
        commands = (episode / "commands.jsonl").read_text().splitlines()
        assert frames and max(frame["stamp_ns"] for frame in frames) < 1.0e9 + 5e6
        assert json.loads(commands[-1])["stamp_ns"] > 1.4e9, "the last frames' future"
        assert meta["trajectory"][0] == pytest.approx([pose.x, pose.y, pose.yaw], abs=1e-3)


def test_recovery_states_leave_out_the_start_and_are_drawn_reproducibly():
    waiting = [(0.0, 0.0, 0.0)] * 10  # a slow policy standing at its start
    moving = [(0.1 * tick, 0.0, 0.0) for tick in range(1, 11)]
    drives = [(Origin(7), waiting + moving), (Origin(8), waiting)]
    every_state = draw_states(drives, every=2, count=5, seed=0)
    assert [origin.seed for origin, _ in every_state] == [7] * 5
    assert [pose.x for _, pose in every_state] == pytest.approx([0.1, 0.3, 0.5, 0.7, 0.9])
    some = draw_states(drives, every=2, count=3, seed=0)
    assert some == draw_states(drives, every=2, count=3, seed=0)
    assert len(some) == 3 and all(state in every_state for state in some)
    assert [pose.x for _, pose in some] == sorted(pose.x for _, pose in some)
    with pytest.raises(ValueError, match=r"5 states away from their start.*fewer than the 6"):
        draw_states(drives, every=2, count=6, seed=0)


def _dataset(root: Path, seeds: dict[str, tuple[int, str]]) -> Path:
    """Episode folders with a meta.json each and a manifest naming their splits."""
    split: dict[str, list[str]] = {"train": [], "val": []}
    for name, (seed, part) in seeds.items():
        (root / "episodes" / name).mkdir(parents=True)
        meta = {"source": "sim", "seed": seed, "record": recording_settings(SMALL)}
        (root / "episodes" / name / "meta.json").write_text(json.dumps(meta))
        split[part].append(name)
    (root / "manifest.json").write_text(json.dumps({"split": split}))
    return root


def test_a_round_drives_the_training_arenas_and_numbers_its_episodes_after_the_last(tmp_path):
    dataset = _dataset(
        tmp_path,
        {
            "episode_000000": (3, "train"),
            "episode_000001": (4, "val"),
            "episode_001000": (3, "train"),  # an earlier round's, in the same arena
        },
    )
    assert training_arenas(dataset) == ([Origin(3)], SMALL)
    config = RecoveryConfig(count=2, duration_s=0.5, label_window_s=0.5)
    drives, made = record_round(dataset, ConstantPolicy("forward_0.2_1.0s"), config)
    assert [episode.seed for episode in drives.episodes] == [3], "not the validation arena"
    assert made.episodes == 2
    names = sorted(path.name for path in (dataset / "episodes").iterdir())
    assert names[-2:] == ["episode_001001", "episode_001002"]
    for name in names[-2:]:
        meta = json.loads((dataset / "episodes" / name / "meta.json").read_text())
        with TurtleBotSim(3, SMALL.sim) as sim:
            start = sim.arena.start_pose
        assert meta["seed"] == 3 and meta["start_pose"] != pytest.approx(list(start))
        assert meta["frame_shape"] == [48, 64], "recorded as the dataset's episodes were"


def test_a_round_needs_a_prepared_simulated_dataset_and_says_so(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"manifest.json is missing: prepare the dataset"):
        training_arenas(tmp_path)
    dataset = _dataset(tmp_path, {"episode_000000": (3, "train")})
    meta = dataset / "episodes" / "episode_000000" / "meta.json"
    meta.write_text(json.dumps({"source": "rosbag", "instruction": "go to the red cylinder"}))
    with pytest.raises(ValueError, match=r"episode_000000/meta.json names no simulated arena"):
        training_arenas(dataset)
    meta.write_text(json.dumps({"source": "sim", "seed": 3}))
    with pytest.raises(ValueError, match=r"episode_000000/meta.json does not say how it was"):
        training_arenas(dataset)


def test_a_round_refuses_training_episodes_recorded_with_different_settings(tmp_path):
    dataset = _dataset(tmp_path, {"episode_000000": (3, "train"), "episode_000001": (4, "train")})
    meta_path = dataset / "episodes" / "episode_000001" / "meta.json"
    meta = json.loads(meta_path.read_text())
    meta["record"]["camera_hz"] = 5.0
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"recorded with 2 different settings \(episode_000000; e"):
        training_arenas(dataset)


def test_recording_settings_are_the_config_they_were_written_from():
    from litevla.sim.record import recorded_config

    config = RecordConfig(camera_hz=5.0, time_limit_s=30.0, show_progress=True)
    settings = json.loads(json.dumps(recording_settings(config)))
    assert "show_progress" not in settings
    assert recorded_config(settings) == RecordConfig(
        camera_hz=5.0, time_limit_s=30.0, show_progress=False
    )


def _name_family(dataset: Path, name: str, family: str, colour: str) -> None:
    meta_path = dataset / "episodes" / name / "meta.json"
    meta = {**json.loads(meta_path.read_text()), "family": family, "target": {"colour": colour}}
    meta_path.write_text(json.dumps(meta))


def test_a_round_in_benchmark_family_rooms_draws_them_again_by_their_rule(tmp_path):
    from litevla.sim.suite import make_episode, training_episodes

    episode = training_episodes(1, ("search",))[0]
    dataset = _dataset(tmp_path, {"episode_000000": (episode.seed, "train")})
    _name_family(dataset, "episode_000000", "search", episode.colour)
    ((origin,), _) = training_arenas(dataset)
    assert origin == Origin(episode.seed, "search", episode.colour)
    assert origin.arena() == make_episode("search", episode.seed).arena
    config = RecoveryConfig(count=1, duration_s=0.5, label_window_s=0.5)
    _, made = record_round(dataset, ConstantPolicy("turn_left_0.5_1.0s"), config)
    assert made.episodes == 1
    meta = json.loads((dataset / "episodes" / "episode_001000" / "meta.json").read_text())
    assert meta["family"] == "search" and meta["seed"] == episode.seed
    target = episode.arena.target
    assert (meta["target"]["x"], meta["target"]["y"]) == (target.x, target.y), "the family's room"


def test_a_room_driven_under_every_colour_is_an_arena_per_colour(tmp_path):
    """A ``suite_every_colour`` dataset drives one room once per colour: a round drives it
    under each, not four times under the colour its seed names."""
    from litevla.sim.suite import COLOURS, training_episodes

    episode = training_episodes(1, ("choose",))[0]
    names = {f"episode_{i:06d}": (episode.seed, "train") for i in range(len(COLOURS))}
    dataset = _dataset(tmp_path, names)
    for name, colour in zip(names, COLOURS, strict=True):
        _name_family(dataset, name, "choose", colour)
    origins, _ = training_arenas(dataset)
    assert [origin.colour for origin in origins] == sorted(COLOURS)
    assert [origin.arena().target.colour for origin in origins] == sorted(COLOURS)
    assert {origin.arena().start_pose for origin in origins} == {episode.arena.start_pose}


def _suite_episode(root: Path, name: str, episode, colour: str, split: str, **meta) -> None:
    """A recorded benchmark-family episode's meta.json: its room named ``colour``, and a
    trajectory that stands at its start, then turns in place there."""
    x, y, yaw = episode.arena.start_pose
    trajectory = [[x, y, yaw]] + [[x, y, yaw + 0.3 * tick] for tick in range(1, 21)]
    (root / name).mkdir(parents=True)
    fields = {"seed": episode.seed, "family": episode.family, "split": split}
    meta = {**fields, "target": {"colour": colour}, "trajectory": trajectory, **meta}
    (root / name / "meta.json").write_text(json.dumps(meta))


def test_other_colour_states_are_training_views_named_for_another_cylinder(tmp_path):
    """Each state is one the operator passed in a training episode (no validation room, no
    recovery), with a colour that episode did not name, one in view where there is one."""
    from litevla.sim.suite import COLOURS, training_episodes
    from litevla.sim.world import visible

    choose, reach = training_episodes(2, ("choose", "reach"))[::2]
    _suite_episode(tmp_path, "episode_000000", choose, choose.colour, "train")
    _suite_episode(tmp_path, "episode_000001", reach, reach.colour, "val")
    _suite_episode(tmp_path, "episode_001000", reach, reach.colour, "train", recovery={})
    starts = other_colour_starts(tmp_path, count=20, seed=0, sim=SMALL.sim)
    assert starts == other_colour_starts(tmp_path, count=20, seed=0, sim=SMALL.sim)
    assert {(o.seed, o.family) for o, _ in starts} == {(choose.seed, "choose")}
    assert all(o.colour in COLOURS and o.colour != choose.colour for o, _ in starts)
    room = choose.arena
    for origin, pose in starts:
        assert origin.arena().target.colour == origin.colour, "the room drawn again, renamed"
        seen = {
            room.cylinders[k].colour for k in visible(room, (pose.x, pose.y, pose.yaw), SMALL.sim)
        }
        if seen - {choose.colour}:
            assert origin.colour in seen, f"{origin.colour} named, {seen} in view"
    assert len({o.colour for o, _ in starts}) > 1, "each view's own colours"
    (tmp_path / "episode_000002").mkdir()
    (tmp_path / "episode_000002" / "meta.json").write_text(json.dumps({"seed": 1}))
    with pytest.raises(ValueError, match=r"episode_000002/meta.json is not a benchmark-family"):
        other_colour_starts(tmp_path, count=1, seed=0, sim=SMALL.sim)
