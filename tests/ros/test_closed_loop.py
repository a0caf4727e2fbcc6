"""Closed loop through ROS 2 with a learned policy: camera -> model -> /cmd_vel -> target.

The policy is a tiny model trained in the fixture (about a minute and a half) on one arena:
the scripted operator's drive there, and the oracle's action chunks on the same route (see
``oracle_samples``). It then runs through the sim bridge and ``litevla-infer`` in that arena,
with the torch backend and with its GGUF export. It learned this arena, so the test proves the
ROS loop around a trained model, not generalisation: ``litevla eval sim`` measures the default
policy on 20 held-out arenas, collisions included (a policy can creep into the target it
reached; this test asks only that it gets there and stays).
"""

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

pytest.importorskip("torch", reason="trains a policy: runs in the main venv, not in .venv-jazzy")

from litevla.control import ExecutorConfig
from litevla.data.prepare import prepare_dataset
from litevla.model.prompt import action_question
from litevla.policy import Prediction
from litevla.ros import sim_instruction
from litevla.ros.parameters import STATUS_TOPIC
from litevla.runtime import PolicyConfig, load_policy
from litevla.sim.evaluate import EvalConfig, OraclePolicy, evaluate_episode
from litevla.sim.record import RecordConfig, record_dataset
from litevla.training.config import OptimConfig
from litevla.training.data import Sample, action_samples

from ..overfit import train_tiny_policy

ARENA = 1000
"""The arena whose operator episode the policy learns, and where it drives."""


class RecordingPolicy:
    """Passes queries to ``policy`` and keeps each frame with its answer as a training sample."""

    def __init__(self, policy: OraclePolicy, folder: Path) -> None:
        self.policy, self.folder = policy, folder
        self.samples: list[Sample] = []
        folder.mkdir(parents=True)

    def predict(self, image: np.ndarray, instruction: str) -> Prediction:
        prediction = self.policy.predict(image, instruction)
        path = self.folder / f"{len(self.samples):04d}.png"
        Image.fromarray(image).save(path)
        self.samples.append(Sample(path, action_question(instruction), prediction.text, True))
        return prediction


def replaced_after(latency_s: float) -> EvalConfig:
    """Each answer arrives ``latency_s`` after its frame and replaces the running chunk."""
    executor = ExecutorConfig(execution="replace_on_arrival")
    return EvalConfig(executor=executor, latency_s=(latency_s,))


def oracle_samples(folder: Path, latency_s: float) -> list[Sample]:
    """The oracle's queries in ``ARENA`` when each answer replaces the chunk ``latency_s`` late.

    The operator turns until aligned within a hair and drives on from there, so a policy that
    saw only its drive meets other bearings as soon as its own turns end elsewhere: 0.5 s
    chunks overshoot, the ROS loop's 0.1 s replacements land wherever latency puts them. Such a
    policy stopped 0.56 m from the target in the synchronous sim. With frames from two chunk
    lengths it still stopped 0.5 m from it in 7 of 12 runs of a ROS-like loop (the newest answer
    replacing the chunk after 50-150 ms); with the five below, in none of 12, nor of 20 when
    trained on AVX2 kernels instead of AVX-512.
    """
    recorders: list[RecordingPolicy] = []

    def recording_oracle(sim):
        recorders.append(RecordingPolicy(OraclePolicy(sim), folder))
        return recorders[-1]

    assert evaluate_episode(recording_oracle, ARENA, replaced_after(latency_s)).success
    return recorders[0].samples


@pytest.fixture(scope="module")
def arena_policy(tmp_path_factory):
    """Merged checkpoint of a tiny model trained on ``ARENA``. It reaches the target there in
    the synchronous sim, with whole chunks and with 0.1 s ones, so a failure below is the ROS
    loop's."""
    root = tmp_path_factory.mktemp("arena_policy")
    record_dataset(root / "data", 1, ARENA, RecordConfig(show_progress=False))
    prepare_dataset(root / "data")  # one episode: all of it lands in the train split
    samples = action_samples(root / "data", "train")
    for latency_s in (0.5, 0.35, 0.25, 0.15, 0.1):
        samples += oracle_samples(root / f"oracle_{latency_s}s", latency_s)
    optim = OptimConfig(epochs=30, batch_size=16, lr=2e-3, warmup_steps=10)
    merged = train_tiny_policy(root, samples, optim, "arena policy")
    policy = load_policy(PolicyConfig(backend="torch", checkpoint=str(merged)))
    whole_chunks = EvalConfig(executor=ExecutorConfig(execution="stop_and_wait"))
    for config in (whole_chunks, replaced_after(0.1)):  # the second as in ROS
        episode = evaluate_episode(lambda sim: policy, ARENA, config)
        assert episode.success, (config, episode.final_distance_m, episode.actions[-20:])
    return merged


@pytest.fixture(scope="module")
def arena_gguf(arena_policy, tmp_path_factory):
    from litevla.edge.export import ExportConfig, export_gguf

    out = tmp_path_factory.mktemp("arena_gguf")
    export_gguf(arena_policy, out, ExportConfig())  # Q4_0 text model, as deployed
    return out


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
        execution="replace_on_arrival",  # what the policy's samples were taken under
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


def test_a_trained_policy_drives_to_the_target_through_ros_beside_a_busy_core(
    ros, arena_policy, busy_core
):
    drive_to_the_target(ros, "torch", arena_policy)


def test_its_gguf_export_drives_to_the_target_through_ros_beside_a_busy_core(
    ros, arena_gguf, busy_core
):
    drive_to_the_target(ros, "gguf", arena_gguf)
