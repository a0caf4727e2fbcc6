"""Inference backends behind the one :class:`~litevla.policy.Policy` interface.

``load_policy(PolicyConfig(backend="bnb-hybrid", checkpoint=...))`` returns a policy whose
``predict(image, instruction)`` gives a :class:`~litevla.policy.Prediction` with the parsed
action, the raw text and the latency per phase. Heavy libraries load only for the backend
asked for; ``gguf`` never imports torch.
"""

from __future__ import annotations

from litevla.policy import Policy
from litevla.runtime.config import BACKENDS, PolicyConfig, resolve

__all__ = ["BACKENDS", "PolicyConfig", "load_policy"]


def load_policy(config: PolicyConfig) -> Policy:
    """Build the policy ``config.backend`` names, with what ``config`` leaves open taken from
    the checkpoint's ``policy.json`` (:func:`~litevla.runtime.config.resolve`)."""
    config = resolve(config)
    if config.backend == "gguf":
        from litevla.runtime.gguf_backend import GgufPolicy

        return GgufPolicy(config)
    from litevla.runtime.torch_backend import TorchPolicy

    return TorchPolicy(config)
