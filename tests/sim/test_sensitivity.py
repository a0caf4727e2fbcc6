"""The side and colour probes tell a policy that sees them from one that does not."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from litevla.policy import Prediction, prediction_from_text
from litevla.sim.evaluate import ConstantPolicy
from litevla.sim.sensitivity import SensitivityConfig, sensitivity


def _dataset(root: Path) -> Path:
    """Validation frames with a bright patch on the left or right, and one training frame."""
    rows = []
    for k in range(12):
        image = np.zeros((16, 16, 3), np.uint8)
        image[:, :4] = 255 if k % 2 else 0
        image[:, -4:] = 0 if k % 2 else 255
        name = f"frames/{k}.png"
        (root / "frames").mkdir(parents=True, exist_ok=True)
        Image.fromarray(image).save(root / name)
        verb = "turn_left" if k % 2 else "turn_right"
        rows.append(
            {
                "image": name,
                "split": "train" if k == 11 else "val",
                "verb": "forward" if k in (8, 9) else verb,
                "search": k == 10,  # a search turn has no side to mirror
                "instruction": "drive to the red cylinder" if k < 10 else "reach the cube",
            }
        )
    pd.DataFrame(rows).to_parquet(root / "samples.parquet")
    return root


class SidePolicy:
    """Turns towards the bright half of the frame, for the red cylinder only."""

    def predict(self, image: np.ndarray, instruction: str) -> Prediction:
        if "red" not in instruction.split():
            return prediction_from_text("stop", {})
        left = image[:, : image.shape[1] // 2].mean() > image[:, image.shape[1] // 2 :].mean()
        return prediction_from_text(f"turn_{'left' if left else 'right'}_0.5_1.0s", {})


def test_a_policy_that_sees_side_and_colour_is_told_from_one_that_does_not(tmp_path):
    dataset = _dataset(tmp_path)
    seeing = sensitivity(SidePolicy(), dataset)
    assert (seeing.turn_frames, seeing.mirrored) == (8, 8), "not forward, search or training"
    assert seeing.answers == {"turn_left": {"turn_right": 4}, "turn_right": {"turn_left": 4}}
    assert (seeing.colour_frames, seeing.colour_changed) == (10, 10), "frames naming a colour"
    blind = sensitivity(ConstantPolicy("turn_left_0.5_1.0s"), dataset, SensitivityConfig(frames=3))
    assert (blind.turn_frames, blind.mirrored, blind.colour_changed) == (3, 0, 0)
    assert blind.answers == {"turn_left": {"turn_left": 3}}
    assert "mirrored with the image on 0 of 3 turn frames" in blind.summary()


def test_a_dataset_without_validation_frames_is_refused(tmp_path):
    dataset = _dataset(tmp_path)
    samples = pd.read_parquet(dataset / "samples.parquet").assign(split="train")
    samples.to_parquet(dataset / "samples.parquet")
    with pytest.raises(ValueError, match="no validation frames to probe"):
        sensitivity(SidePolicy(), dataset)
