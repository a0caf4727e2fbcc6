"""Three synthetic scenes and the action a tiny policy learns for each (see ``tiny_policy``)."""

import numpy as np

INSTRUCTION = "drive to the red cylinder"
SCENES = {
    "red": ((200, 40, 40), "turn_left_0.5_1.0s"),
    "green": ((40, 200, 40), "forward_0.2_3.0s"),
    "blue": ((40, 40, 200), "stop"),
}


def scene(name: str, seed: int = 0) -> np.ndarray:
    """A noisy frame of one colour; the policy learned one action per colour."""
    noise = np.random.default_rng(seed).integers(-25, 25, (224, 224, 3))
    return np.clip(np.array(SCENES[name][0]) + noise, 0, 255).astype(np.uint8)
