"""Phase 4, multimodal grounding: RGB + depth + thermal as image tokens within a budget.

- `views`: the `ModalityImage` interface (`DepthImage`, `ThermalImage` on fixed physical
  scales), the `VisualTokenBudget` of a SmolVLM-family model and `pack_views`, which fits the
  views into the images the budget allows.
- `render`: `ModalityCamera`, depth and a synthetic thermal channel from the simulated
  TurtleBot's camera (imports mujoco).

Nothing here imports mujoco except `roadmap.multimodal.render`.
"""

from roadmap.multimodal.views import (
    IMAGE_WRAPPER_TOKENS,
    DepthImage,
    ModalityImage,
    ThermalImage,
    VisualTokenBudget,
    mosaic,
    pack_views,
)

__all__ = [
    "IMAGE_WRAPPER_TOKENS",
    "DepthImage",
    "ModalityImage",
    "ThermalImage",
    "VisualTokenBudget",
    "mosaic",
    "pack_views",
]
