"""Closed loop through ROS 2 with the trained default policy: camera -> model -> /cmd_vel.

The policy is the embedded default (``make train``): trained here first when ``runs/`` has no
current run, which takes about ten minutes on 2 cores. It drives the simulated robot through the
sim bridge and ``litevla-infer`` in a held-out arena, with the torch backend and with its GGUF
export. ``litevla eval sim`` measures its success rate over 20 held-out arenas; this proves the
ROS loop around it.
"""

import json
import time

import pytest

from litevla.ros import sim_instruction
from litevla.ros.sim_bridge import STATUS_TOPIC

ARENA = 1000
"""A held-out arena (evaluation seeds start at 1000), the one the demo's ROS stage drives in."""


@pytest.fixture(scope="module")
def default_policy():
    from litevla.training.train import default_policy

    return default_policy() / "merged"


@pytest.fixture(scope="module")
def default_gguf(default_policy, tmp_path_factory):
    from litevla.edge.export import ExportConfig, export_gguf

    out = tmp_path_factory.mktemp("default_gguf")
    export_gguf(default_policy, out, ExportConfig())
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
    assert statuses[-1][1]["collision_steps"] == 0, statuses[-1][1]
    assert {a.split("_")[0] for a in actions} >= {"turn", "forward"}, actions[-40:]


def test_the_trained_policy_drives_to_the_target_through_ros(ros, default_policy):
    drive_to_the_target(ros, "torch", default_policy)


def test_its_gguf_export_drives_to_the_target_through_ros(ros, default_gguf):
    drive_to_the_target(ros, "gguf", default_gguf)
