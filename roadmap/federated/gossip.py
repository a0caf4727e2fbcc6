"""LoRA deltas between robots: the one message type, its wire format, and push gossip.

What leaves a robot is an `AdapterDelta`: the LoRA A/B matrices of its adapter (a LoRA
adapter *is* the delta to the frozen base, ``B @ A``) plus four fields of metadata. The type
admits nothing else: keys must be PEFT adapter keys, and `decode_delta` rejects payloads with
any other tensor or metadata field, so no image, depth map or pose can ride along.

On the wire a delta is a safetensors file (what PEFT saves adapters as). Gossip is epidemic
push: each round a robot sends the newest delta it knows from every origin to ``fanout``
random peers, so a delta reaches all ``n`` robots in about ``log n`` rounds with no server and
no robot talking to every other.
"""

from __future__ import annotations

import json
import re
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from safetensors.numpy import load, save

ADAPTER_KEY = re.compile(r"[\w.]+\.lora_[AB]\.weight")
"""Keys of ``peft.get_peft_model_state_dict`` for LoRA: ``<module path>.lora_A.weight``."""
METADATA_FIELDS = ("origin", "version", "num_samples", "base")


@dataclass(frozen=True, eq=False)
class AdapterDelta:
    """One robot's LoRA adapter, as shared with its peers (compared by identity: arrays)."""

    origin: str
    """The robot that trained it."""
    version: int
    """The origin's counter; peers keep only the newest version of each origin."""
    num_samples: int
    """Local training samples behind it: its weight in FedAvg."""
    base: str
    """Fingerprint of the frozen base model it adapts; deltas of different bases never mix."""
    tensors: Mapping[str, np.ndarray]
    """LoRA A and B matrices (float32) by PEFT state-dict key."""

    def __post_init__(self) -> None:
        foreign = [key for key in self.tensors if not ADAPTER_KEY.fullmatch(key)]
        if foreign:
            raise ValueError(
                f"delta from {self.origin!r} carries {foreign[:3]}, which are not LoRA adapter "
                "keys; only adapter weights may leave a robot"
            )
        if not self.tensors:
            raise ValueError(f"delta from {self.origin!r} has no adapter tensors")
        if self.num_samples < 1 or self.version < 0:
            raise ValueError(
                f"delta from {self.origin!r}: num_samples must be >= 1 and version >= 0, got "
                f"{self.num_samples} and {self.version}"
            )


def encode_delta(delta: AdapterDelta) -> bytes:
    """The wire format: safetensors bytes, metadata in its header."""
    metadata = {name: str(getattr(delta, name)) for name in METADATA_FIELDS}
    tensors = {key: np.ascontiguousarray(value, np.float32) for key, value in delta.tensors.items()}
    return save(tensors, metadata=metadata)


def decode_delta(payload: bytes) -> AdapterDelta:
    """Parse and check one payload; anything but an adapter delta raises ValueError."""
    try:
        (header_size,) = struct.unpack("<Q", payload[:8])
        header = json.loads(payload[8 : 8 + header_size])
        tensors = load(payload)
    except Exception as error:  # safetensors raises its own error types on corrupt bytes
        raise ValueError(f"payload is not a safetensors file: {error}") from error
    metadata = header.get("__metadata__", {})
    if set(metadata) != set(METADATA_FIELDS):
        raise ValueError(
            f"payload metadata has fields {sorted(metadata)}; expected {list(METADATA_FIELDS)}"
        )
    return AdapterDelta(
        origin=metadata["origin"],
        version=int(metadata["version"]),
        num_samples=int(metadata["num_samples"]),
        base=metadata["base"],
        tensors=tensors,
    )


class Transport(Protocol):
    """Point-to-point byte messages between robots (a ROS 2 topic, a socket, a radio link)."""

    def peers(self) -> tuple[str, ...]:
        """The robots this one can reach now."""
        ...

    def send(self, peer: str, payload: bytes) -> None: ...

    def receive(self) -> list[bytes]:
        """Payloads that arrived since the last call."""
        ...


class GossipNetwork:
    """In-process reference transport: one mailbox per robot and a log of every payload."""

    def __init__(self) -> None:
        self.mailboxes: dict[str, list[bytes]] = {}
        self.sent: list[tuple[str, str, bytes]] = []
        """Every (sender, receiver, payload) so far: what an eavesdropper would see."""

    def endpoint(self, robot_id: str) -> NetworkEndpoint:
        if robot_id in self.mailboxes:
            raise ValueError(f"robot {robot_id!r} is already on this network")
        self.mailboxes[robot_id] = []
        return NetworkEndpoint(self, robot_id)


class NetworkEndpoint:
    """One robot's `Transport` on a `GossipNetwork`."""

    def __init__(self, network: GossipNetwork, robot_id: str) -> None:
        self.network = network
        self.robot_id = robot_id

    def peers(self) -> tuple[str, ...]:
        return tuple(sorted(r for r in self.network.mailboxes if r != self.robot_id))

    def send(self, peer: str, payload: bytes) -> None:
        self.network.mailboxes[peer].append(payload)
        self.network.sent.append((self.robot_id, peer, payload))

    def receive(self) -> list[bytes]:
        inbox = self.network.mailboxes[self.robot_id]
        payloads, inbox[:] = inbox[:], []
        return payloads


class AdapterGossip:
    """One robot's gossip state: the newest delta of every origin it has heard of."""

    def __init__(self, robot_id: str, transport: Transport, fanout: int = 1, seed: int = 0) -> None:
        self.robot_id = robot_id
        self.transport = transport
        self.fanout = fanout
        self.known: dict[str, AdapterDelta] = {}
        self.rejected: list[str] = []
        """Why each refused payload was refused (a peer's bug or an attack, not a crash)."""
        self._rng = np.random.default_rng(seed)

    def share(self, delta: AdapterDelta) -> None:
        """Offer this robot's own newest adapter from the next round on."""
        if delta.origin != self.robot_id:
            raise ValueError(f"robot {self.robot_id!r} cannot share a delta of {delta.origin!r}")
        self._keep(delta)

    def _keep(self, delta: AdapterDelta) -> None:
        held = self.known.get(delta.origin)
        if held is None or delta.version > held.version:
            self.known[delta.origin] = delta

    def gossip_round(self) -> None:
        """Take in what arrived, then push everything known to ``fanout`` random peers."""
        for payload in self.transport.receive():
            try:
                self._keep(decode_delta(payload))
            except ValueError as error:
                self.rejected.append(str(error))
        peers = self.transport.peers()
        if not peers or not self.known:
            return
        targets = self._rng.choice(peers, size=min(self.fanout, len(peers)), replace=False)
        payloads = [encode_delta(delta) for delta in self.known.values()]
        for peer in targets:
            for payload in payloads:
                self.transport.send(str(peer), payload)
