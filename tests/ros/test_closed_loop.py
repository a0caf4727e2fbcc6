"""Closed loop through ROS 2 with a learned policy: camera -> model -> /cmd_vel -> target.

The policy is a tiny model trained in the fixture (about a minute) on the scripted operator's
drive in one arena, then run through the sim bridge and ``litevla-infer`` in that arena, with
the torch backend and with its GGUF export. It learned this arena, so the test proves the ROS
loop around a trained model, not generalisation: ``litevla eval sim`` measures the default
policy on 20 held-out arenas, collisions included (a policy can creep into the target it
reached; this test asks only that it gets there and stays).
"""

import json
import time

import pytest

from litevla.data.prepare import prepare_dataset
from litevla.ros import sim_instruction
from litevla.ros.sim_bridge import STATUS_TOPIC
from litevla.sim.record import RecordConfig, record_dataset
from litevla.training.config import OptimConfig
from litevla.training.data import action_samples

from ..overfit import train_tiny_policy

ARENA = 1000
"""The arena whose operator episode the policy learns, and where it drives."""


@pytest.fixture(scope="module")
def arena_policy(tmp_path_factory):
    """Merged checkpoint of a tiny model trained on the operator's drive in ``ARENA``."""
    root = tmp_path_factory.mktemp("arena_policy")
    record_dataset(root / "data", 1, ARENA, RecordConfig(show_progress=False))
    prepare_dataset(root / "data")  # one episode: all of it lands in the train split
    optim = OptimConfig(epochs=60, batch_size=16, lr=2e-3, warmup_steps=10)
    return train_tiny_policy(root, action_samples(root / "data", "train"), optim, "arena policy")


@pytest.fixture(scope="module")
def arena_gguf(arena_policy, tmp_path_factory):
    from litevla.edge.export import ExportConfig, export_gguf

    out = tmp_path_factory.mktemp("arena_gguf")
    # Q8_0: after Q4_0 this one-episode policy stopped 2-3 cm outside the success radius in
    # one run of four, depending on which frames the real-time loop caught (the default
    # policy's Q4_0 export is driven by `make demo` on 20 held-out arenas)
    export_gguf(arena_policy, out, ExportConfig(quant="Q8_0"))
    return out


def drive_to_the_target(ros, backend, checkpoint):
    from geometry_msgs.msg import Twist
    from std_msgs.msg import String

    for topic, kind in (("/cmd_vel", Twist), ("/litevla/action", String), (STATUS_TOPIC, String)):
        ros.listen(topic, kind)
    ros.start("bridge", "sim_bridge", seed=ARENA)
    ros.start(
        "infer",
        "infer_node",
        backend=backend,
        checkpoint=checkpoint,
        instruction=sim_instruction(ARENA),
    )
    ros.wait_for("/litevla/action", 3, timeout_s=60)
    ros.wait_for(STATUS_TOPIC, 2, timeout_s=30)
    deadline, reached_at = time.time() + 40, None
    while time.time() < deadline and (reached_at is None or time.time() < reached_at + 3):
        if json.loads(ros.messages(STATUS_TOPIC)[-1][1].data)["reached_target"]:
            reached_at = reached_at or time.time()
        time.sleep(0.25)
    statuses = [(t, json.loads(msg.data)) for t, msg in ros.messages(STATUS_TOPIC)]
    actions = [msg.data for _, msg in ros.messages("/litevla/action")]
    assert reached_at is not None, (statuses[-1][1], actions[-40:])
    # It stays at the target: every status of the last 2 s is within the success radius.
    assert all(s["reached_target"] for t, s in statuses if t > reached_at + 1), actions[-40:]
    assert {a.split("_")[0] for a in actions} >= {"turn", "forward"}, actions[-40:]


def test_a_trained_policy_drives_to_the_target_through_ros(ros, arena_policy):
    drive_to_the_target(ros, "torch", arena_policy)


def test_its_gguf_export_drives_to_the_target_through_ros(ros, arena_gguf):
    drive_to_the_target(ros, "gguf", arena_gguf)
