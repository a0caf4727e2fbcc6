"""``policy.json``: what a trained policy knows about itself, kept beside its weights.

Training writes it into the merged checkpoint and ``litevla export-gguf`` copies it into the
export (and ``litevla quantize`` into its bnb variant), so the plan length, horizon, frame
side, prompt (and where the frame sits in it) and recommended executor travel with the
weights: :func:`litevla.runtime.load_policy`, the ROS node, the evaluator and the benchmark
default to it, and a value given by hand that contradicts it is refused.
"""

from __future__ import annotations

import json
from dataclasses import MISSING, astuple, dataclass, fields
from pathlib import Path

from litevla.actions import check_max_actions
from litevla.config import check_choices
from litevla.control import ExecutionPolicy, ExecutorConfig
from litevla.model.prompt import FramePosition
from litevla.shipped import checkpoint_path

POLICY_FILE = "policy.json"
"""What a trained policy knows about itself, beside its weights (merged folder, GGUF export)."""


class PolicyFileError(ValueError):
    """A ``policy.json`` that cannot be read, or a setting that contradicts it."""


@dataclass(frozen=True)
class PolicySpec:
    """The facts a policy was trained with, which every consumer defaults to."""

    plan_actions: int
    """Most actions one answer lists (the labels' ``plan_actions``)."""
    chunk_horizon_s: float
    """Seconds of driving one answer covers (the labels' ``chunk_horizon_s``)."""
    lookahead_s: float
    """Seconds between a frame and the command it was labelled with."""
    image_side_px: int
    """Square side of the frames the vision tower was trained on."""
    prompt: str
    """The question asked, with ``{instruction}`` where the task goes."""
    execution: ExecutionPolicy
    """The executor to run it with: ``stop_and_wait`` for single actions, ``latency_aware``
    for plans (the combination ``experiments/latency`` found to keep a slow model moving)."""
    frame_position: FramePosition = "before_question"
    """Where the frame sat in the prompt it was trained on; every backend prompts it so."""

    def __post_init__(self) -> None:
        check_max_actions(self.plan_actions)
        check_choices(self)


def recommended_execution(plan_actions: int) -> ExecutionPolicy:
    return "latency_aware" if plan_actions > 1 else "stop_and_wait"


def write_policy_spec(folder: Path, spec: PolicySpec) -> Path:
    """Write ``spec``, leaving out the fields at their default: a field added later (with a
    default) leaves the file of a policy that does not use it as it was, so a retraining
    gives a shipped checkpoint's bytes again and an older install still reads it."""
    facts = {
        field.name: value
        for field, value in zip(fields(spec), astuple(spec), strict=True)
        if field.default is MISSING or value != field.default
    }
    path = Path(folder) / POLICY_FILE
    path.write_text(json.dumps(facts, indent=2) + "\n")
    return path


def trained_frame_position(folder: Path) -> FramePosition:
    """Where the policy in ``folder`` was trained to see its frame; SmolVLM's order (before
    the question) for a model without ``policy.json``."""
    spec = read_policy_spec(folder)
    return "before_question" if spec is None else spec.frame_position


def read_policy_spec(folder: Path) -> PolicySpec | None:
    """The ``policy.json`` in ``folder``; None where there is none (an untrained model)."""
    path = Path(folder) / POLICY_FILE
    if not path.is_file():
        return None
    try:
        return PolicySpec(**json.loads(path.read_text()))
    except (ValueError, TypeError) as error:
        raise PolicyFileError(f"{path} is not a valid {POLICY_FILE}: {error}") from error


def default_execution(folder: Path) -> ExecutionPolicy:
    """The executor ``folder``'s policy recommends (a shipped checkpoint's short name works too);
    the executor's default where it says none."""
    spec = read_policy_spec(checkpoint_path(folder))
    return spec.execution if spec else ExecutorConfig.execution
