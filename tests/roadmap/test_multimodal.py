"""Phase 4: depth and thermal from the simulated camera, and views packed into a token budget."""

import numpy as np
import pytest
from PIL import Image

from litevla.model.build import SMOLVLM_256M, TINY
from litevla.sim.robot import TurtleBotSim
from litevla.sim.world import SimConfig, obstacle_distance
from litevla.training.tiny_base import init_tiny
from roadmap.multimodal import DepthImage, ThermalImage, VisualTokenBudget, mosaic, pack_views
from roadmap.multimodal.render import ModalityCamera


def test_depth_is_the_distance_to_the_wall_in_front() -> None:
    sim = TurtleBotSim(0, SimConfig())
    half = sim.arena.size_m / 2
    ys = np.linspace(-half + 0.3, half - 0.3, 41)
    gaps = obstacle_distance(sim.arena, half - 0.5, ys, include_target=True)
    assert gaps.max() > 0.45, "test set-up: no free lane in front of the +x wall"
    sim.place(half - 0.5, float(ys[np.argmax(gaps)]), 0.0)
    with ModalityCamera(sim) as camera:
        frames = camera.capture()
    # the camera sits 0.1 m ahead of the base centre, 0.4 m from the wall, pitched 10 deg down
    along_axis = 0.4 / np.cos(np.deg2rad(sim.config.camera_pitch_deg))
    height, width = frames.depth_m.shape
    assert frames.depth_m[height // 2, width // 2] == pytest.approx(along_axis, abs=0.01)
    assert frames.rgb.shape == (height, width, 3)
    assert frames.thermal_c.max() < 25.0  # no warm target in view


def viewpoint(sim: TurtleBotSim, distance_m: float = 1.0) -> tuple[float, float, float]:
    """A spot ``distance_m`` from the target with the clearest line of sight, facing it."""
    target, half = sim.arena.target, sim.arena.size_m / 2 - sim.config.base_radius_m
    best, best_gap = None, 0.0
    along = np.linspace(0.0, 1.0, 40)
    for angle in np.linspace(-np.pi, np.pi, 72, endpoint=False):
        x, y = target.x + distance_m * np.cos(angle), target.y + distance_m * np.sin(angle)
        if max(abs(x), abs(y)) > half:
            continue
        xs, ys = x + along * (target.x - x), y + along * (target.y - y)
        gap = obstacle_distance(sim.arena, xs, ys, include_target=False).min()
        if gap > best_gap:
            best, best_gap = (float(x), float(y), float(angle + np.pi)), gap
    assert best is not None and best_gap > 0.2, "test set-up: no clear view of the target"
    return best


def test_thermal_shows_the_target_where_the_camera_sees_it() -> None:
    sim = TurtleBotSim(0, SimConfig())
    x, y, facing = viewpoint(sim)
    columns = {}
    with ModalityCamera(sim) as camera:
        for turn in (-0.3, 0.3, np.pi):
            sim.place(x, y, facing + turn)
            hot = camera.capture().thermal_c > 28.0
            columns[turn] = np.nonzero(hot)[1].mean() if hot.any() else None
    width = sim.config.image_width
    assert columns[0.3] > width / 2  # turned left: the target moves to the right of the image
    assert columns[-0.3] < width / 2
    assert columns[np.pi] is None  # facing away: nothing warm


def test_modality_images_use_one_fixed_scale_in_every_frame() -> None:
    depth = DepthImage(near_m=0.1, far_m=4.0)
    assert depth.to_image(np.array([[0.05, 0.1, 4.0, 9.0]]))[0, :, 0].tolist() == [255, 255, 0, 0]
    grey = depth.to_image(np.array([[0.5, 1.0, 2.0]]))[0, :, 0]
    assert grey[0] > grey[1] > grey[2]  # nearer is brighter
    alone = depth.to_image(np.full((1, 1), 1.0))
    among_others = depth.to_image(np.array([[0.2, 1.0, 3.5]]))
    assert alone[0, 0, 0] == among_others[0, 1, 0]  # no per-frame normalisation
    thermal = ThermalImage(min_c=15.0, max_c=40.0)
    assert thermal.to_image(np.array([[15.0, 27.5, 40.0]]))[0, :, 0].tolist() == [0, 128, 255]


def views() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    return {name: rng.integers(0, 256, (224, 224, 3), dtype=np.uint8) for name in ("rgb", "d", "t")}


@pytest.mark.parametrize(("images", "expected"), [(1, 1), (2, 2), (3, 3), (5, 3)])
def test_pack_views_never_exceeds_the_budget(images: int, expected: int) -> None:
    budget = VisualTokenBudget.for_arch(TINY, max_tokens=images * (49 + 3))
    packed = pack_views(views(), budget)
    assert len(packed) == expected
    assert budget.tokens(len(packed)) <= budget.max_tokens
    if len(packed) > 1:
        assert np.array_equal(packed[0], views()["rgb"])  # RGB keeps its own, whole image


def test_views_without_an_image_of_their_own_share_a_mosaic() -> None:
    source = views()
    rgb, *mosaics = pack_views(source, VisualTokenBudget.for_arch(TINY, max_tokens=2 * 52))
    assert np.array_equal(rgb, source["rgb"]) and len(mosaics) == 1
    # two views on a 2x2 grid: depth top left, thermal top right, each as 2x2-pixel means
    halved = np.round(source["t"].astype(float).reshape(112, 2, 112, 2, 3).mean(axis=(1, 3)))
    assert np.array_equal(mosaics[0][:112, 112:], halved)
    assert not mosaics[0][112:].any()
    assert np.array_equal(mosaic([source["d"]]), source["d"])  # one view: the view itself
    with pytest.raises(ValueError, match="cannot hold one image"):
        pack_views(source, VisualTokenBudget.for_arch(SMOLVLM_256M, max_tokens=60))


def test_the_budget_counts_what_the_idefics3_processor_inserts(tmp_path) -> None:
    from transformers import AutoProcessor

    processor = AutoProcessor.from_pretrained(init_tiny(tmp_path / "tiny"))
    budget = VisualTokenBudget.for_arch(TINY, max_tokens=1000)
    text = processor(text=["hello"], return_tensors="np")["input_ids"].shape[1]
    for count in (1, 3):
        frames = [Image.fromarray(view) for view in list(views().values())[:count]]
        encoded = processor(
            text=["<image>" * count + "hello"], images=[frames], return_tensors="np"
        )
        assert encoded["input_ids"].shape[1] - text == budget.tokens(count)
