"""Closed loop through ROS 2 with a learned policy: camera -> model -> /cmd_vel -> target.

The policy is the shipped default one (``experiments/checkpoints/default``, trained by ``make
train``) and its shipped GGUF export, in held-out arena 1000. Each first drives that arena in
the synchronous sim, with whole chunks and with the 0.05-0.15 s replacements of a ROS loop,
and reaches the target there, so a failure below is the loop's. The test proves the ROS loop
around the deployed models, not generalisation: ``litevla eval suite`` measures the policies
on the benchmark (a policy can creep into the target it reached; this test asks only that it
gets there and stays).
"""

import json
import subprocess
import sys
import time

import pytest

pytest.importorskip("torch", reason="checks the policy in the sim first: runs in the main venv")

from litevla.control import ExecutorConfig
from litevla.ros import sim_instruction
from litevla.ros.parameters import STATUS_TOPIC
from litevla.runtime import PolicyConfig, load_policy
from litevla.sim.evaluate import EvalConfig, evaluate_episode

from .conftest import REPO

ARENA = 1000
"""A held-out arena (the default policy trained on arenas 0-79) that it reaches."""
SHIPPED = {"torch": "default", "gguf": "default-gguf"}
"""The shipped checkpoint each backend drives."""


@pytest.fixture(scope="module", params=sorted(SHIPPED))
def shipped_policy(request):
    """The backend and shipped checkpoint, once it has reached the target in ``ARENA`` in the
    synchronous sim with whole chunks and with each answer replacing the chunk as in ROS."""
    backend = request.param
    checkpoint = REPO / "experiments" / "checkpoints" / SHIPPED[backend]
    policy = load_policy(PolicyConfig(backend=backend, checkpoint=checkpoint, threads=1))
    configs = [EvalConfig(executor=ExecutorConfig(execution="stop_and_wait"))] + [
        EvalConfig(executor=ExecutorConfig(execution="replace_on_arrival"), latency_s=(late,))
        for late in (0.05, 0.1, 0.15)
    ]
    for config in configs:
        episode = evaluate_episode(lambda sim: policy, ARENA, config)
        assert episode.success, (config, episode.final_distance_m, episode.actions[-20:])
    return backend, checkpoint


@pytest.fixture
def busy_core():
    """A second CPU-bound process beside the loop for the whole drive, as on a robot whose
    other software keeps one core busy."""
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    yield hog
    hog.kill()
    hog.wait()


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
        execution="replace_on_arrival",  # each answer as soon as it comes, as checked above
        threads=1,  # the core the busy process leaves
    )
    # a deadline, not a speed bar: before its first answer the node imports torch and runs a
    # warm-up query beside a busy core
    ros.wait_for("/litevla/action", 3, timeout_s=240)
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


def test_the_shipped_policy_drives_to_the_target_through_ros_beside_a_busy_core(
    ros, shipped_policy, busy_core
):
    drive_to_the_target(ros, *shipped_policy)
