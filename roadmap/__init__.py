"""The paper's EDGE-VLA-ROADMAP (Fig. 3, Sec. VI): phase 1 is ``litevla``, phases 2-6 live here.

`PHASES` is the machine-readable roadmap: what each phase's reference implements and what
remains research. The Figure 3 script draws from it and ``roadmap/README.md`` tabulates it, so
a change to a reference changes its entry here. Importing ``roadmap`` (or any phase package)
loads neither torch, mujoco nor rclpy; the modules that need them say so.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Phase:
    """One roadmap phase and where it stands in this repository."""

    number: int
    name: str
    """The phase's title in the paper's Fig. 3."""
    paper_subphases: tuple[str, ...]
    """Its three sub-phases as the paper's Sec. VI lists them."""
    package: str
    """The importable package holding its code."""
    reference: str
    """What the code here does, and how it is tested."""
    not_done: str
    """What it does not do: the research that remains."""


PHASES: tuple[Phase, ...] = (
    Phase(
        number=1,
        name="LiteVLA on Ground Robots",
        paper_subphases=(
            "teleoperated RGB + action data",
            "LoRA fine-tuning (r=8, alpha=8, dropout 0.1)",
            "NF4 quantisation on a Raspberry Pi 4 with ROS 2 nodes",
        ),
        package="litevla",
        reference="The paper's system: recording, LoRA training, 4-bit and GGUF backends and "
        "ROS 2 nodes, on the simulated TurtleBot when no real one is at hand.",
        not_done="Tracked in the top-level README's Status table.",
    ),
    Phase(
        number=2,
        name="Extension to Drones",
        paper_subphases=("3-D actuation", "IMU-altimeter state fusion", "domain randomisation"),
        package="roadmap.drone",
        reference="A strict 3-D action language (ascend_0.5_2.0s, yaw_left_0.3_1.0s, ...) "
        "mapped to a body-frame 6-DoF twist; a Kalman filter over altitude, climb rate and "
        "accelerometer bias; a level MuJoCo body with velocity loops, wind and noisy sensors, "
        "its mass, wind and sensor errors drawn per seed.",
        not_done="No rotor or attitude dynamics, no drone camera, dataset or trained drone "
        "policy, no constrained decoding of the drone language, no ROS 2 or PX4/MAVLink bridge, no "
        "horizontal position estimate.",
    ),
    Phase(
        number=3,
        name="Multi-Agent Coordination",
        paper_subphases=(
            "TaskGraph",
            "ROS 2 DDS shared state",
            "collision avoidance and graceful degradation",
        ),
        package="roadmap.multi_agent",
        reference="A TaskGraph with dependencies and leaderless greedy assignment; agent "
        "states as JSON over a transport interface (in process, and std_msgs/String over "
        "DDS on loopback); sampled reciprocal velocity obstacles; silent peers (timeout) "
        "become static obstacles and lose their tasks to live robots, which slow down.",
        not_done="Agents are holonomic discs, not diff-drive bases under the VLA; no "
        "consensus when robots disagree on state, no shared map or localisation, no "
        "heterogeneous skills; tested in a 2-D kinematic world.",
    ),
    Phase(
        number=4,
        name="Multimodal Grounding",
        paper_subphases=(
            "RGB + depth + thermal fusion",
            "pixel-shuffle tokenisation",
            "quantisation-aware fusion",
        ),
        package="roadmap.multimodal",
        reference="MuJoCo depth and a synthetic thermal channel (per-object temperatures from "
        "segmentation, coarse and noisy) from the TurtleBot camera; fixed-scale images per "
        "modality; a visual-token budget, checked against the real Idefics3 processor, that "
        "gives views their own image or a shared mosaic.",
        not_done="No policy is trained or evaluated on the extra views; no learned fusion, no "
        "quantisation-aware fusion, no thermal physics or real sensors.",
    ),
    Phase(
        number=5,
        name="Continual / Reinforcement Learning",
        paper_subphases=("on-device experience replay", "online LoRA updates", "safe PPO"),
        package="roadmap.continual",
        reference="A fixed-memory reservoir replay buffer; adapter-only online LoRA updates "
        "with PEFT (reward-weighted cloning of what the shield executed); a clearance shield "
        "that vetoes ground actions that would collide; the safe-PPO learner interface with "
        "its Lagrange multiplier and advantage.",
        not_done="No PPO learner, no reward design, no online update of the SmolVLM backbone "
        "itself (tested on a small policy head), no guarantee beyond the shield's one rule.",
    ),
    Phase(
        number=6,
        name="Collaborative Edge Reasoning",
        paper_subphases=(
            "LoRA-delta gossip between peers",
            "weighted merging with rollback validation",
            "federated safety without raw sensor data",
        ),
        package="roadmap.federated",
        reference="Adapter deltas (LoRA tensors plus four metadata fields, safetensors on the "
        "wire) gossiped by epidemic push over a transport interface; FedAvg weighted by "
        "sample count; rollback when the merge scores worse on local validation; payloads "
        "that carry anything but adapter weights are refused.",
        not_done="Only an in-process transport; no secure aggregation, differential privacy "
        "or Byzantine-robust merging (adapters can still leak or poison); A and B are "
        "averaged separately, not their product.",
    ),
)
