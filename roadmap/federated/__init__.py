"""Phase 6, collaborative edge reasoning: LoRA deltas gossiped, merged, kept or rolled back.

- `gossip`: `AdapterDelta` (adapter tensors + four metadata fields, nothing else), its
  safetensors wire format, the `Transport` interface with the in-process `GossipNetwork`, and
  `AdapterGossip`, epidemic push of the newest delta of every robot.
- `merge`: `fedavg` weighted by sample count, and `merge_or_rollback` on local validation.
- `adapters`: PEFT state dict <-> arrays and the base-model fingerprint (imports torch).

Nothing here imports torch except `roadmap.federated.adapters`.
"""

from roadmap.federated.gossip import (
    AdapterDelta,
    AdapterGossip,
    GossipNetwork,
    Transport,
    decode_delta,
    encode_delta,
)
from roadmap.federated.merge import MergeDecision, fedavg, merge_or_rollback

__all__ = [
    "AdapterDelta",
    "AdapterGossip",
    "GossipNetwork",
    "MergeDecision",
    "Transport",
    "decode_delta",
    "encode_delta",
    "fedavg",
    "merge_or_rollback",
]
