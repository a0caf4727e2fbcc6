"""Phase 5: replay, the shield on the simulated base, online LoRA learning, safe PPO's pieces."""

import itertools

import numpy as np
import pytest
import torch

from litevla.actions import STOP, Action, parse_action
from litevla.sim.robot import TurtleBotSim
from litevla.sim.world import SimConfig, obstacle_distance
from roadmap.continual import (
    Clearance,
    ClearanceShield,
    Experience,
    LagrangeMultiplier,
    ReplayBuffer,
    lagrangian_advantage,
    shielded_experience,
)
from roadmap.continual.lora import check_adapters_only, online_lora_update


def test_the_reservoir_keeps_old_experience_in_fixed_memory() -> None:
    buffer = ReplayBuffer(capacity=200, observation_size=3, seed=0)
    memory = buffer.nbytes
    for step in range(10_000):
        buffer.add(Experience(np.full(3, step, np.float32), action=step % 4, reward=1.0))
    assert len(buffer) == 200 and buffer.seen == 10_000 and buffer.nbytes == memory
    kept = buffer.observations[:, 0]
    # a uniform sample of the whole stream; first-in-first-out would hold only steps >= 9800
    assert 0.35 < np.mean(kept < 5_000) < 0.65
    assert np.array_equal(buffer.actions, kept.astype(int) % 4)  # rows stay whole
    batch = buffer.sample(64)
    assert batch.observations.shape == (64, 3) and set(batch.actions) <= {0, 1, 2, 3}
    with pytest.raises(ValueError, match="shape"):
        buffer.add(Experience(np.zeros(4, np.float32), 0, 1.0))


def clearance_of(sim: TurtleBotSim) -> Clearance:
    """How far the round base can drive straight ahead and back before its rim touches."""
    pose, travel = sim.pose(), np.arange(0.0, 3.0, 0.005)

    def free(heading: float) -> float:
        xs = pose.x + travel * np.cos(heading)
        ys = pose.y + travel * np.sin(heading)
        gap = obstacle_distance(sim.arena, xs, ys, include_target=True)
        touching = np.nonzero(gap < sim.config.base_radius_m)[0]
        return float(travel[touching[0]]) if touching.size else float(travel[-1])

    return Clearance(front_m=free(pose.yaw), rear_m=free(pose.yaw + np.pi))


def collides(sim: TurtleBotSim, action: Action) -> bool:
    for _ in range(round(action.duration_s / 0.05)):
        sim.step(action.linear_x, action.angular_z, 0.05)
        if sim.in_collision():
            return True
    return False


def against_the_wall(yaw: float) -> TurtleBotSim:
    """The base 0.33 m (rim to wall) from the +x wall, facing it (yaw 0) or its back to it."""
    sim = TurtleBotSim(0, SimConfig())
    half = sim.arena.size_m / 2
    ys = np.linspace(-half + 0.3, half - 0.3, 41)
    gaps = obstacle_distance(sim.arena, half - 0.5, ys, include_target=True)
    assert gaps.max() > 0.45, "test set-up: no free lane in front of the +x wall"
    sim.place(half - 0.5, float(ys[np.argmax(gaps)]), yaw)
    return sim


@pytest.mark.parametrize(
    ("yaw", "text", "vetoed"),
    [
        (0.0, "forward_0.2_3.0s", True),  # 0.60 m towards the wall, 0.33 m free
        (0.0, "forward_0.1_2.0s", False),
        (0.0, "turn_left_0.5_2.0s", False),
        (0.0, "stop", False),
        (np.pi, "backward_0.2_3.0s", True),
        (np.pi, "backward_0.1_2.0s", False),
    ],
)
def test_the_shield_vetoes_exactly_what_would_collide(yaw: float, text: str, vetoed: bool) -> None:
    proposal = parse_action(text)
    verdict = ClearanceShield().filter(proposal, clearance_of(against_the_wall(yaw)))
    assert verdict.vetoed == (proposal if vetoed else None)
    assert verdict.action == (STOP if vetoed else proposal)
    assert collides(against_the_wall(yaw), proposal) == vetoed  # unshielded, in MuJoCo
    assert not collides(against_the_wall(yaw), verdict.action)


VOCABULARY = (parse_action("forward_0.2_2.0s"), parse_action("turn_left_0.5_1.0s"), STOP)
"""The policy head's action vocabulary; forward travels 0.4 m."""


def test_online_lora_learns_from_the_shield_until_it_rarely_vetoes(lora_policy) -> None:
    policy = lora_policy(features=2, actions=len(VOCABULARY))
    with torch.no_grad():  # the shipped base prefers "forward" everywhere
        policy.base_model.model.v_proj.bias.copy_(torch.tensor([2.0, 0.0, 0.0]))
    base = {k: v.clone() for k, v in policy.named_parameters() if "lora_" not in k}
    rng = np.random.default_rng(0)
    shield, buffer = ClearanceShield(), ReplayBuffer(capacity=500, observation_size=2, seed=0)
    optimizer = torch.optim.Adam([p for p in policy.parameters() if p.requires_grad], lr=1e-2)

    def propose(observations: np.ndarray) -> list[Action]:
        with torch.no_grad():
            chosen = policy(torch.from_numpy(observations)).argmax(dim=1)
        return [VOCABULARY[i] for i in chosen.tolist()]

    def veto_rate(observations: np.ndarray) -> float:
        verdicts = [
            shield.filter(action, Clearance(*obs))
            for action, obs in zip(propose(observations), observations, strict=True)
        ]
        return float(np.mean([v.vetoed is not None for v in verdicts]))

    held_out = rng.uniform(0.0, 2.0, (500, 2)).astype(np.float32)
    before = veto_rate(held_out)
    for step in range(400):  # the robot lives: propose, shield, remember, now and then learn
        observation = rng.uniform(0.0, 2.0, 2).astype(np.float32)
        verdict = shield.filter(propose(observation[None])[0], Clearance(*observation))
        buffer.add(shielded_experience(observation, verdict, VOCABULARY))
        if step % 50 == 49:
            online_lora_update(policy, optimizer, buffer, steps=40, batch_size=64)
    after = veto_rate(held_out)
    assert before > 0.15  # forward with less than 0.45 m free
    assert after < 0.03
    clear = held_out[held_out[:, 0] > 0.8]
    assert np.mean([a == VOCABULARY[0] for a in propose(clear)]) > 0.9  # still drives on
    for name, value in policy.named_parameters():
        if "lora_" not in name:
            assert torch.equal(value, base[name]), f"base weight {name} changed"
    with pytest.raises(ValueError, match="may only change LoRA adapters"):
        check_adapters_only(torch.nn.Linear(2, 2))


def test_the_lagrange_multiplier_tracks_the_cost_constraint() -> None:
    multiplier = LagrangeMultiplier(cost_limit=0.05, lr=0.5)
    rising = [multiplier.update(mean_cost=0.3) for _ in range(10)]
    assert all(b > a for a, b in itertools.pairwise(rising))
    for _ in range(100):
        multiplier.update(mean_cost=0.0)
    assert multiplier.value == 0.0  # constraint met: no penalty left
    # a risky action with more reward loses to a safe one once the multiplier is high
    reward_advantage, cost_advantage = np.array([1.0, 0.6]), np.array([1.0, 0.0])
    assert np.argmax(lagrangian_advantage(reward_advantage, cost_advantage, 0.0)) == 0
    assert np.argmax(lagrangian_advantage(reward_advantage, cost_advantage, 2.0)) == 1
