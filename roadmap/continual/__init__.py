"""Phase 5, continual / reinforcement learning: replay, online LoRA, a shield, safe PPO's API.

- `replay`: `ReplayBuffer`, fixed-memory reservoir of `Experience` on the device.
- `safety`: `ClearanceShield` (vetoes ground actions that would not fit the free space),
  `shielded_experience`, the `SafePolicyLearner` interface with PPO-Lagrangian's
  `LagrangeMultiplier` and `lagrangian_advantage`.
- `lora`: `online_lora_update`, adapter-only updates from the buffer (imports torch).

Nothing here imports torch except `roadmap.continual.lora`.
"""

from roadmap.continual.replay import Batch, Experience, ReplayBuffer
from roadmap.continual.safety import (
    Clearance,
    ClearanceShield,
    LagrangeMultiplier,
    SafePolicyLearner,
    SafetyShield,
    Verdict,
    lagrangian_advantage,
    shielded_experience,
)

__all__ = [
    "Batch",
    "Clearance",
    "ClearanceShield",
    "Experience",
    "LagrangeMultiplier",
    "ReplayBuffer",
    "SafePolicyLearner",
    "SafetyShield",
    "Verdict",
    "lagrangian_advantage",
    "shielded_experience",
]
