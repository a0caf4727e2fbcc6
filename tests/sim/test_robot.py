"""The simulated base: velocity tracking, contacts, camera, determinism, lazy mujoco import."""

import hashlib
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from litevla.sim.robot import TurtleBotSim
from litevla.sim.world import SimConfig, make_arena, obstacle_distance


def open_spot(sim: TurtleBotSim) -> tuple[float, float]:
    """The floor point farthest from every wall and object."""
    half = sim.arena.size_m / 2
    xs, ys = np.meshgrid(np.linspace(-half, half, 81), np.linspace(-half, half, 81))
    gap = obstacle_distance(sim.arena, xs, ys, include_target=True)
    k = np.unravel_index(np.argmax(gap), gap.shape)
    return float(xs[k]), float(ys[k])


@pytest.mark.parametrize(
    ("linear", "angular"),
    [(0.2, 0.0), (-0.1, 0.0), (0.0, 0.5), (0.0, -0.5), (0.1, 0.25)],
    ids=["forward", "backward", "turn_left", "turn_right", "arc"],
)
def test_measured_twist_tracks_the_command(linear: float, angular: float) -> None:
    sim = TurtleBotSim(3, SimConfig(num_obstacles=0))
    x, y = open_spot(sim)
    sim.place(x, y, 0.0)
    sim.step(linear, angular, 0.5)  # settle
    measured = []
    for _ in range(20):
        sim.step(linear, angular, 0.05)
        measured.append(sim.velocity())
        assert not sim.in_collision()
    v, w = np.mean(measured, axis=0)
    assert v == pytest.approx(linear, rel=0.05, abs=0.005)
    assert w == pytest.approx(angular, rel=0.05, abs=0.01)


def test_turn_left_is_counter_clockwise() -> None:
    sim = TurtleBotSim(3, SimConfig(num_obstacles=0))
    sim.place(*open_spot(sim), 0.0)
    sim.step(0.0, 0.5, 1.0)
    assert 0.4 < sim.pose().yaw < 0.6


def test_driving_into_a_wall_is_a_collision() -> None:
    sim = TurtleBotSim(0, SimConfig())
    half = sim.arena.size_m / 2
    ys = np.linspace(-half + 0.3, half - 0.3, 41)
    gaps = obstacle_distance(sim.arena, half - 0.5, ys, include_target=True)
    assert gaps.max() > 0.45, "test set-up: no free lane in front of the +x wall"
    sim.place(half - 0.5, float(ys[np.argmax(gaps)]), 0.0)  # facing the +x wall, 0.33 m away
    assert not sim.in_collision()
    assert sim.clearance() == pytest.approx(0.5 - sim.config.base_radius_m, abs=0.01)
    touched = []
    for _ in range(60):
        sim.step(0.2, 0.0, 0.05)
        touched.append(sim.in_collision())
    assert not touched[0]
    assert any(touched)


def _hue_fraction(image: np.ndarray, rgb: tuple[float, float, float]) -> float:
    """Fraction of saturated pixels within 15 degrees of hue of `rgb`."""
    hsv = np.asarray(Image.fromarray(image).convert("HSV")).astype(float)
    target = np.asarray(
        Image.fromarray(np.uint8([[np.asarray(rgb) * 255]])).convert("HSV"), dtype=float
    )[0, 0]
    hue_gap = np.abs((hsv[..., 0] - target[0] + 128) % 256 - 128) * 360 / 256
    return float(np.mean((hue_gap < 15) & (hsv[..., 1] > 100)))


@pytest.mark.parametrize("seed", [5, 6, 7, 10], ids=["green", "red", "blue", "yellow"])
def test_camera_image_shows_the_target_when_facing_it(seed: int) -> None:
    config = SimConfig(image_height=96, image_width=128)
    sim = TurtleBotSim(seed, config)
    target = sim.arena.target
    angles = np.linspace(-np.pi, np.pi, 36, endpoint=False)
    xs, ys = target.x + 0.6 * np.cos(angles), target.y + 0.6 * np.sin(angles)
    k = int(np.argmax(obstacle_distance(sim.arena, xs, ys, include_target=True)))
    sim.place(float(xs[k]), float(ys[k]), float(angles[k] + np.pi))
    facing = sim.render()
    assert facing.shape == (96, 128, 3)
    assert facing.dtype == np.uint8
    assert facing.std() > 10
    assert _hue_fraction(facing, target.rgb) > 0.05
    sim.place(float(xs[k]), float(ys[k]), float(angles[k]))
    assert _hue_fraction(sim.render(), target.rgb) < 0.01
    sim.close()


def _run_digest(seed: int) -> str:
    """sha256 over every frame and pose of a fixed command sequence."""
    digest = hashlib.sha256()
    with TurtleBotSim(seed, SimConfig(image_height=64, image_width=64)) as sim:
        for tick in range(40):
            sim.step(0.15, 0.4 * np.sin(tick / 5), 0.05)
            digest.update(sim.render().tobytes())
            digest.update(np.array(sim.data.qpos).tobytes())
    return digest.hexdigest()


def test_same_seed_gives_identical_frames_and_trajectory() -> None:
    assert _run_digest(11) == _run_digest(11)


def test_different_seeds_give_different_arenas() -> None:
    a, b = make_arena(11, SimConfig()), make_arena(12, SimConfig())
    assert a != b
    assert a.cylinders[0].x != b.cylinders[0].x
    assert a.floor_rgb != b.floor_rgb
    assert _run_digest(11) != _run_digest(12)


def test_importing_litevla_does_not_import_mujoco() -> None:
    code = (
        "import sys, litevla, litevla.sim, litevla.sim.world; "
        "assert 'mujoco' not in sys.modules, 'mujoco was imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
