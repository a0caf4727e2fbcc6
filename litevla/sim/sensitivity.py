"""What a policy's answer depends on: the side of the frame, and the colour the instruction names.

A closed-loop score says that a policy fails, not why. Two probes on a prepared simulated
dataset's validation frames say whether it sees the two things the benchmark's families
need (docs/benchmark.md):

- **side**: on frames labelled with a turn (not a search turn, which has no side to mirror),
  the same frame mirrored left to right, same instruction. A policy that sees where the target
  is answers ``turn_left`` for one and ``turn_right`` for the other; one that does not answers
  both alike.
- **colour**: on any frame, the same image with the next colour named instead. A policy that
  reads the instruction answers otherwise wherever the two cylinders call for different
  actions; one that ignores it never does.

Two hundred frames per probe take under a minute with the tiny policy, where the benchmark's
instruction-swap runs take minutes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from PIL import Image

from litevla.config import check_choices
from litevla.policy import Policy
from litevla.sim.world import TARGET_COLOURS

MIRRORED_VERB = {"turn_left": "turn_right", "turn_right": "turn_left"}


@dataclass(frozen=True)
class SensitivityConfig:
    """How many validation frames each probe reads, drawn by ``seed``."""

    frames: int = 200
    seed: int = 0

    def __post_init__(self) -> None:
        check_choices(self)


@dataclass(frozen=True)
class Sensitivity:
    """The two probes' counts on one policy and dataset."""

    turn_frames: int
    """Validation frames labelled with a turn that is not a search turn."""
    mirrored: int
    """Of those, the answers whose verb mirrored with the image (left for right)."""
    answers: dict[str, dict[str, int]]
    """Verb answered for the frame, then for its mirror image: how many frames each."""
    colour_frames: int
    """Validation frames whose instruction names a colour."""
    colour_changed: int
    """Of those, the answers that changed when the next colour was named."""

    def summary(self) -> str:
        pairs = ", ".join(
            f"{own}/{mirror} {count}"
            for own, row in sorted(self.answers.items())
            for mirror, count in sorted(row.items())
        )
        return (
            f"side: the answer mirrored with the image on {self.mirrored} of {self.turn_frames} "
            f"turn frames (answer/mirrored answer: {pairs})\n"
            f"colour: the answer changed with the named colour on {self.colour_changed} of "
            f"{self.colour_frames} frames"
        )


def _verb(policy: Policy, image: np.ndarray, instruction: str) -> str:
    prediction = policy.predict(image, instruction)
    return prediction.plan[0].verb if prediction.parsed else "invalid"


def _other_colour(instruction: str) -> str | None:
    """``instruction`` with its colour replaced by the next one, None if it names none."""
    colours = list(TARGET_COLOURS)
    named = [colour for colour in colours if colour in instruction.split()]
    if len(named) != 1:
        return None
    other = colours[(colours.index(named[0]) + 1) % len(colours)]
    return " ".join(other if word == named[0] else word for word in instruction.split())


def sensitivity(
    policy: Policy, dataset: Path, config: SensitivityConfig = SensitivityConfig()
) -> Sensitivity:
    """Both probes on ``config.frames`` validation frames of the prepared ``dataset`` each."""
    samples = pd.read_parquet(dataset / "samples.parquet")
    val = samples[samples["split"] == "val"]
    if val.empty:
        raise ValueError(f"{dataset}: no validation frames to probe")
    rng = np.random.default_rng(config.seed)
    search = val["search"] if "search" in val else pd.Series(False, index=val.index)
    turns = val[val["verb"].isin(list(MIRRORED_VERB)) & ~search.astype(bool)]
    turns = turns.iloc[rng.permutation(len(turns))[: config.frames]]
    answers: dict[str, dict[str, int]] = {}
    mirrored = 0
    for row in turns.itertuples():
        image = np.asarray(Image.open(dataset / row.image).convert("RGB"))
        own = _verb(policy, image, row.instruction)
        mirror = _verb(policy, np.ascontiguousarray(image[:, ::-1]), row.instruction)
        row_of = answers.setdefault(own, {})
        row_of[mirror] = row_of.get(mirror, 0) + 1
        mirrored += MIRRORED_VERB.get(own) == mirror
    swapped = val.assign(other=val["instruction"].map(_other_colour))
    named = swapped[swapped["other"].notna()]
    named = named.iloc[rng.permutation(len(named))[: config.frames]]
    changed = 0
    for row in named.itertuples():
        image = np.asarray(Image.open(dataset / row.image).convert("RGB"))
        own = policy.predict(image, row.instruction).text
        changed += policy.predict(image, row.other).text != own
    return Sensitivity(
        turn_frames=len(turns),
        mirrored=mirrored,
        answers=answers,
        colour_frames=len(named),
        colour_changed=changed,
    )
