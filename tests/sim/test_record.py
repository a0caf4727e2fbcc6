"""Recording: two jittered timestamped streams, deterministic per seed, real recorder on disk."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from litevla.sim.record import RecordConfig, drive_episode, record_dataset
from litevla.sim.robot import TurtleBotSim
from litevla.sim.world import SimConfig

SMALL = RecordConfig(
    sim=SimConfig(image_height=48, image_width=64), time_limit_s=6.0, show_progress=False
)


class ListRecorder:
    """Keeps what an episode feeds it, in memory."""

    def __init__(self) -> None:
        self.frames: list[tuple[bytes, int]] = []
        self.commands: list[tuple[float, float, int]] = []

    def add_frame(self, image: np.ndarray, stamp_ns: int) -> None:
        assert image.shape == (48, 64, 3) and image.dtype == np.uint8
        self.frames.append((image.tobytes(), stamp_ns))

    def add_command(self, linear: float, angular: float, stamp_ns: int) -> None:
        self.commands.append((linear, angular, stamp_ns))


def _record(seed: int) -> ListRecorder:
    recorder = ListRecorder()
    with TurtleBotSim(seed, SMALL.sim) as sim:
        drive_episode(sim, recorder, seed, SMALL)
    return recorder


def test_streams_have_their_own_rates_and_jittered_integer_stamps() -> None:
    recorder = _record(21)
    assert len(recorder.commands) == 120  # 6 s at 20 Hz, the time limit cuts the episode
    assert 50 <= len(recorder.frames) <= 60  # 10 Hz, minus the odd dropped frame
    command_stamps = np.array([stamp for *_, stamp in recorder.commands])
    frame_stamps = np.array([stamp for _, stamp in recorder.frames])
    for stamps, period_ns in ((command_stamps, 50_000_000), (frame_stamps, 100_000_000)):
        assert all(isinstance(stamp, int) and stamp >= 0 for stamp in stamps.tolist())
        offset = (stamps + period_ns // 2) % period_ns - period_ns // 2
        assert np.abs(offset).max() < 20_000_000  # within a few sigma of 3 ms
        assert np.abs(offset[1:]).max() > 0  # jittered, not exact multiples
    assert np.all(np.diff(frame_stamps) > 0)


def test_same_seed_records_the_same_episode() -> None:
    first, second = _record(21), _record(21)
    assert first.frames == second.frames
    assert first.commands == second.commands
    assert first.commands != _record(22).commands


def test_camera_rate_must_divide_the_teleop_rate() -> None:
    with pytest.raises(ValueError, match="whole multiple"):
        RecordConfig(camera_hz=15.0)


def test_record_dataset_writes_episodes_with_the_real_recorder(tmp_path: Path) -> None:
    config = RecordConfig(
        sim=SimConfig(image_height=48, image_width=64), time_limit_s=2.0, show_progress=False
    )
    summary = record_dataset(tmp_path, episodes=2, seed=40, config=config)
    assert summary.episodes == 2
    assert summary.commands == 2 * 40
    assert summary.successes == 0  # 2 s is too short to reach and hold at the target
    episodes = sorted((tmp_path / "episodes").iterdir())
    assert [e.name for e in episodes] == ["episode_000000", "episode_000001"]
    frames = 0
    for seed, episode in zip((40, 41), episodes, strict=True):
        meta = json.loads((episode / "meta.json").read_text())
        assert meta["complete"] is True
        assert meta["source"] == "sim"
        assert meta["seed"] == seed
        assert meta["instruction"].startswith("drive to the ")
        assert meta["target"]["colour"] in meta["instruction"]
        assert meta["outcome"] == "timeout"
        assert meta["num_commands"] == 40
        frames += meta["num_frames"]
        assert len(list((episode / "frames").glob("*.png"))) == meta["num_frames"]
    assert summary.frames == frames


def test_search_turns_are_marked_so_that_no_flip_reverses_them(tmp_path: Path) -> None:
    # Under `search_turn="left"` the frames before the target is in view are labelled
    # `turn_left` whatever they show; their mirror image would teach `turn_right` for the same
    # view, so prepare marks them and training never flips them.
    from litevla.data.prepare import PrepareConfig, prepare_dataset
    from litevla.sim.operator import OperatorConfig
    from litevla.sim.record import record_arenas
    from litevla.sim.suite import SuiteConfig, family_of, family_seeds, make_episode
    from litevla.training.data import action_samples

    suite = SuiteConfig()
    seeds = family_seeds("dev", "search")[:2]
    arenas = [(seed, make_episode("search", seed, suite).arena) for seed in seeds]
    for rule, out in (("left", tmp_path / "left"), ("shorter", tmp_path / "shorter")):
        config = RecordConfig(
            sim=suite.sim,
            operator=OperatorConfig(search_turn=rule),
            camera_hz=5.0,
            show_progress=False,
        )
        record_arenas(out, arenas, config, lambda seed: {"family": family_of(seed)})
        metas = [json.loads(p.read_text()) for p in sorted(out.glob("episodes/*/meta.json"))]
        prepare_dataset(out, PrepareConfig(val_fraction=0.5))
        samples = pd.read_parquet(out / "samples.parquet")
        if rule == "shorter":
            assert all(meta["searched_until_s"] == 0.0 for meta in metas)
            assert "search" not in samples  # the dataset's columns as before the marking
            continue
        assert all(meta["searched_until_s"] > 0.5 for meta in metas)
        for _, episode in samples.groupby("episode"):
            marked = episode["search"].to_numpy()
            assert marked[0] and not marked[-1]  # a search first, then the drive
            assert not (np.diff(marked.astype(int)) > 0).any()  # one search, at the start
            assert set(episode["verb"][marked]) == {"turn_left"}
        flippable = [
            s.mirror_action for part in ("train", "val") for s in action_samples(out, part)
        ]
        by_split = pd.concat([samples[samples["split"] == part] for part in ("train", "val")])
        assert flippable == (~by_split["search"]).tolist()
