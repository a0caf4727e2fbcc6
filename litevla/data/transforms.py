"""Algorithm 1 step 3: image preprocessing shared by prepare (deterministic) and training (online).

The normalisation itself is the model's image processor's (``litevla.model.build``), the same in
training and at inference; :func:`normalize` is its reference for tests.

Images are HxWx3 uint8 RGB numpy arrays, as recorded. A horizontal flip must mirror the action
too (left and right swap), otherwise the augmentation teaches the wrong turn.
"""

from __future__ import annotations

import numpy as np
from PIL import Image

from litevla.actions import Plan, mirrored_plan

FRAME_SHAPE = (224, 224)
"""(height, width) in pixels."""


def resize(image: np.ndarray, size: tuple[int, int] = FRAME_SHAPE) -> np.ndarray:
    """Bilinear resize to ``size`` = (height, width); returns the image itself if already there."""
    height, width = size
    if image.shape[:2] == (height, width):
        return image
    resized = Image.fromarray(image).resize((width, height), Image.Resampling.BILINEAR)
    return np.asarray(resized)


def normalize(
    image: np.ndarray, mean: tuple[float, float, float], std: tuple[float, float, float]
) -> np.ndarray:
    """Map uint8 [0, 255] to float32 ``(x / 255 - mean) / std`` per channel (HxWx3)."""
    scaled = image.astype(np.float32) / 255.0
    return (scaled - np.asarray(mean, dtype=np.float32)) / np.asarray(std, dtype=np.float32)


def hflip(image: np.ndarray, plan: Plan) -> tuple[np.ndarray, Plan]:
    """Mirror the image left-right and the plan with it (turn_left <-> turn_right)."""
    return image[:, ::-1], mirrored_plan(plan)


def random_hflip(
    image: np.ndarray, plan: Plan, rng: np.random.Generator, p: float = 0.5
) -> tuple[np.ndarray, Plan]:
    """``hflip`` with probability ``p``; draw from ``rng`` each epoch for fresh flips."""
    if rng.random() < p:
        return hflip(image, plan)
    return image, plan
