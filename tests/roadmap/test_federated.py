"""Phase 6: adapter gossip, FedAvg, rollback on local validation, nothing raw on the wire."""

import numpy as np
import pytest
import torch

from roadmap.federated import (
    AdapterDelta,
    AdapterGossip,
    GossipNetwork,
    decode_delta,
    encode_delta,
    fedavg,
    merge_or_rollback,
)
from roadmap.federated.adapters import adapter_tensors, base_fingerprint, load_adapter_tensors
from roadmap.federated.gossip import ADAPTER_KEY

FEATURES, ACTIONS = 4, 3
TASK = np.random.default_rng(42).normal(size=(FEATURES, ACTIONS))
"""The shared skill: the right action for features x is argmax(x @ TASK)."""


def local_data(seed: int, count: int, flipped: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """A robot's own observations and labels; ``flipped`` is a robot that learned it wrong."""
    observations = np.random.default_rng(seed).normal(size=(count, FEATURES)).astype(np.float32)
    scores = observations @ TASK
    return observations, (scores.argmin(1) if flipped else scores.argmax(1))


def train(policy: torch.nn.Module, data: tuple[np.ndarray, np.ndarray], steps: int) -> None:
    optimizer = torch.optim.Adam([p for p in policy.parameters() if p.requires_grad], lr=1e-2)
    observations, labels = torch.from_numpy(data[0]), torch.from_numpy(data[1])
    for _ in range(steps):
        loss = torch.nn.functional.cross_entropy(policy(observations), labels)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()


def accuracy(policy: torch.nn.Module, data: tuple[np.ndarray, np.ndarray]) -> float:
    with torch.no_grad():
        predicted = policy(torch.from_numpy(data[0])).argmax(1).numpy()
    return float(np.mean(predicted == data[1]))


def trained_delta(
    lora_policy, origin: str, data, steps: int
) -> tuple[torch.nn.Module, AdapterDelta]:
    policy = lora_policy(FEATURES, ACTIONS)  # same seed: one base and one adapter init for all
    train(policy, data, steps)
    delta = AdapterDelta(origin, 0, len(data[1]), base_fingerprint(policy), adapter_tensors(policy))
    return policy, delta


def test_fedavg_of_two_adapters_is_their_sample_weighted_mean(lora_policy) -> None:
    _, one = trained_delta(lora_policy, "r1", local_data(1, 50), steps=30)
    policy, three = trained_delta(lora_policy, "r2", local_data(2, 150), steps=30)
    merged = fedavg([one, three])
    assert set(merged) == set(one.tensors) and all(ADAPTER_KEY.fullmatch(k) for k in merged)
    for key, value in merged.items():
        expected = 0.25 * one.tensors[key] + 0.75 * three.tensors[key]
        np.testing.assert_allclose(value, expected, rtol=1e-6, atol=1e-7)
        assert not np.allclose(one.tensors[key], three.tensors[key])  # a real average
    load_adapter_tensors(policy, merged)
    for key, value in adapter_tensors(policy).items():
        np.testing.assert_array_equal(value, merged[key])
    other_base = base_fingerprint(lora_policy(FEATURES, ACTIONS, seed=1))
    assert other_base != one.base == three.base
    with pytest.raises(ValueError, match="different base models"):
        fedavg([one, AdapterDelta("r3", 0, 10, other_base, one.tensors)])


def test_gossip_spreads_every_robots_newest_delta_to_all() -> None:
    network = GossipNetwork()
    robots = [f"r{k}" for k in range(6)]
    gossip = {
        r: AdapterGossip(r, network.endpoint(r), fanout=1, seed=k) for k, r in enumerate(robots)
    }

    def delta(origin: str, version: int) -> AdapterDelta:
        tensors = {"base_model.model.q_proj.lora_A.weight": np.full((2, 4), version, np.float32)}
        return AdapterDelta(origin, version, 10, "base", tensors)

    for robot in robots:
        gossip[robot].share(delta(robot, 0))
    rounds = 0
    while any(len(g.known) < len(robots) for g in gossip.values()):
        for g in gossip.values():
            g.gossip_round()
        rounds += 1
        assert rounds <= 12, {r: sorted(g.known) for r, g in gossip.items()}
    gossip["r0"].share(delta("r0", 1))
    for _ in range(12):
        for g in gossip.values():
            g.gossip_round()
    assert {g.known["r0"].version for g in gossip.values()} == {1}
    with pytest.raises(ValueError, match="cannot share"):
        gossip["r1"].share(delta("r0", 2))


def test_nothing_but_adapter_weights_leaves_a_robot() -> None:
    weights = {"base_model.model.v_proj.lora_B.weight": np.ones((3, 8), np.float32)}
    with pytest.raises(ValueError, match="not LoRA adapter keys"):
        AdapterDelta("r1", 0, 10, "base", {**weights, "camera.image": np.zeros((2, 2))})
    from safetensors.numpy import save

    image = np.zeros((4, 4), np.float32)
    smuggled = [
        save({**weights, "observation": image}, metadata={"origin": "r9", "version": "0",
              "num_samples": "1", "base": "base"}),
        save(weights, metadata={"origin": "r9", "version": "0", "num_samples": "1", "base": "b",
                                "pose": "1.0,2.0"}),
        b"not a safetensors file",
    ]  # fmt: skip
    network = GossipNetwork()
    receiver = AdapterGossip("r1", network.endpoint("r1"))
    sender = network.endpoint("r9")
    for payload in smuggled:
        sender.send("r1", payload)
    receiver.gossip_round()
    assert receiver.known == {} and len(receiver.rejected) == 3
    assert "not LoRA adapter keys" in receiver.rejected[0]
    assert "metadata has fields" in receiver.rejected[1]
    honest = AdapterDelta("r9", 3, 10, "base", weights)
    assert decode_delta(encode_delta(honest)).version == 3


def test_a_merge_that_hurts_locally_is_rolled_back(lora_policy) -> None:
    """r1 learned a little, r2 a lot, r3 learned it wrong from many samples."""
    r1_data, r1_validation = local_data(1, 40), local_data(11, 300)
    r1, r1_delta = trained_delta(lora_policy, "r1", r1_data, steps=15)
    _, r2_delta = trained_delta(lora_policy, "r2", local_data(2, 400), steps=200)
    _, r3_delta = trained_delta(lora_policy, "r3", local_data(3, 2000, flipped=True), steps=200)
    network = GossipNetwork()
    gossip = {}
    for delta in (r1_delta, r2_delta, r3_delta):
        gossip[delta.origin] = AdapterGossip(delta.origin, network.endpoint(delta.origin), 2)
        gossip[delta.origin].share(delta)
    for _ in range(2):
        for g in gossip.values():
            g.gossip_round()
    known = gossip["r1"].known
    assert set(known) == {"r1", "r2", "r3"}

    def load(tensors: dict[str, np.ndarray]) -> None:
        load_adapter_tensors(r1, tensors)

    def score() -> float:
        return accuracy(r1, r1_validation)  # r1's own validation set, never sent

    current = adapter_tensors(r1)
    helpful = merge_or_rollback(current, fedavg([known["r1"], known["r2"]]), load, score)
    assert helpful.accepted and helpful.merged_score > helpful.local_score
    current = adapter_tensors(r1)
    harmful = merge_or_rollback(current, fedavg(list(known.values())), load, score)
    assert not harmful.accepted and harmful.merged_score < harmful.local_score
    for key, value in adapter_tensors(r1).items():
        np.testing.assert_array_equal(value, current[key])  # exactly the adapter it had
    assert accuracy(r1, r1_validation) == harmful.local_score

    # what crossed the network: adapter tensors and the four metadata fields, no raw data
    assert network.sent
    for _, _, payload in network.sent:
        delta = decode_delta(payload)
        assert all(ADAPTER_KEY.fullmatch(key) for key in delta.tensors)
        for observation in r1_data[0][:20]:
            assert observation.tobytes() not in payload
