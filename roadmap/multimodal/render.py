"""RGB, depth and a synthetic thermal channel from the simulated TurtleBot's front camera.

Depth is MuJoCo's own (metres along the optical axis). Thermal is synthetic: each pixel's
temperature is looked up from what the segmentation pass says it sees (the episode's target
warm, like a person or a running machine; the floor a little cooler than the rest), then
averaged down to a thermal sensor's coarse resolution and given its noise. No heat transfer,
emissivity or reflections: enough to test fusion plumbing, not thermal physics.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from types import TracebackType
from typing import Self

os.environ.setdefault("MUJOCO_GL", "egl")  # headless; must precede the first mujoco import

import mujoco
import numpy as np

from litevla.sim.robot import TurtleBotSim
from litevla.sim.world import TARGET_GROUP


@dataclass(frozen=True)
class ThermalScene:
    """Temperatures (degC) of what the camera sees, and the thermal sensor's limits."""

    ambient_c: float = 20.0
    """Walls, boxes, distractor cylinders and anything unlisted."""
    floor_c: float = 18.0
    target_c: float = 36.0
    """The episode's target cylinder, standing in for a warm body."""
    pixel_block: int = 4
    """Camera pixels per thermal pixel along each axis (thermal sensors are coarse)."""
    noise_c: float = 0.05
    """Per-pixel temperature noise (degC), about a microbolometer's NETD."""


@dataclass(frozen=True)
class Frames:
    """One instant from the front camera; all three share its pixel grid."""

    rgb: np.ndarray
    """(H, W, 3) uint8."""
    depth_m: np.ndarray
    """(H, W) float32, metres along the optical axis."""
    thermal_c: np.ndarray
    """(H, W) float32, degrees Celsius."""


class ModalityCamera:
    """Renders `Frames` from a `TurtleBotSim`'s ``front`` camera with one offscreen context."""

    def __init__(
        self, sim: TurtleBotSim, scene: ThermalScene = ThermalScene(), seed: int = 0
    ) -> None:
        height, width = sim.config.image_height, sim.config.image_width
        if height % scene.pixel_block or width % scene.pixel_block:
            raise ValueError(
                f"a {height}x{width} image does not divide into {scene.pixel_block}-px thermal "
                "pixels; pick ThermalScene.pixel_block dividing both sides"
            )
        self.sim = sim
        self.scene = scene
        self._rng = np.random.default_rng(seed)
        self._renderer = mujoco.Renderer(sim.model, height, width)
        model = sim.model
        self._geom_c = np.full(model.ngeom + 1, scene.ambient_c, dtype=np.float32)  # last: none
        self._geom_c[model.geom("floor").id] = scene.floor_c
        self._geom_c[:-1][model.geom_group == TARGET_GROUP] = scene.target_c

    def _render(self) -> np.ndarray:
        self._renderer.update_scene(self.sim.data, camera="front")
        return self._renderer.render()

    def capture(self) -> Frames:
        rgb = self._render()
        self._renderer.enable_depth_rendering()
        depth = self._render()
        self._renderer.disable_depth_rendering()
        self._renderer.enable_segmentation_rendering()
        ids, types = np.moveaxis(self._render(), 2, 0)
        self._renderer.disable_segmentation_rendering()
        geom = np.where(types == mujoco.mjtObj.mjOBJ_GEOM, ids, -1)
        celsius = self._geom_c[geom]  # -1 picks the "none" entry: ambient
        block = self.scene.pixel_block
        height, width = celsius.shape
        coarse = celsius.reshape(height // block, block, width // block, block).mean(axis=(1, 3))
        coarse += self._rng.normal(0.0, self.scene.noise_c, coarse.shape)
        thermal = np.repeat(np.repeat(coarse, block, axis=0), block, axis=1)
        return Frames(rgb, depth.astype(np.float32), thermal.astype(np.float32))

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
