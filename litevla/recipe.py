"""Recipes: a named policy and everything it is trained from, each step built once.

A :class:`Recipe` names a dataset (the arenas or benchmark families the scripted operator
drives, and the labels), the training config, and the DAgger rounds that grow the dataset
from the policy's own states. ``litevla train --recipe NAME`` (``make train``, ``make
train-plan``, ``make train-smollm2``) runs :func:`build`, ``make demo`` the default one.

Every step follows one rule, :func:`built`: a folder is reused when its ``made_from.json``
holds the same inputs (configs, and the content hashes of the folders it is made from), and
made again otherwise, so a changed config or dataset never goes stale silently. The library
functions the steps call do one job on what they are given:
:func:`~litevla.sim.record.record_arenas`, :func:`~litevla.data.prepare.prepare_dataset`,
:func:`~litevla.sim.dagger.record_round`, :func:`~litevla.training.tiny_base.pretrain_tiny_base`,
:func:`~litevla.model.smolvlm.init_smollm2_sim` and :func:`~litevla.training.train.train`.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from litevla.config import check_choices, to_json
from litevla.data.prepare import PrepareConfig
from litevla.hardware import cpu_flags
from litevla.runs import DEFAULT_DATASET, RUNS, SMOLLM2_SIM_BASE_DIR
from litevla.runtime.config import bf16_flags
from litevla.sim.dagger import RecoveryConfig
from litevla.sim.operator import OperatorConfig
from litevla.sim.record import RecordConfig
from litevla.sim.suite import SuiteConfig
from litevla.training.config import (
    SMOLLM2_SIM_BASE,
    TINY_BASE,
    GroundingConfig,
    LoraConfig,
    OptimConfig,
    PretrainStageConfig,
    TrainConfig,
)

MADE_FROM = "made_from.json"
"""The inputs a built folder was made from, written when it is complete."""
STARTED_FROM = "started_from.json"
"""The inputs a resumable build was started from, while it is not complete."""

EpisodeSource = Literal["arenas", "suite", "suite_every_colour"]


def built(
    folder: Path, inputs: Any, build: Callable[[], None], what: str, resumable: bool = False
) -> Path:
    """``folder``, reused when its :data:`MADE_FROM` holds ``inputs`` (JSON values), else
    emptied and made by ``build()``. The record is written last, so a build cut short is
    never reused. A ``resumable`` build cut short is not emptied when :data:`STARTED_FROM`
    shows it was started from the same inputs: ``build()`` goes on from what it left."""
    record, started = folder / MADE_FROM, folder / STARTED_FROM
    if record.exists() and json.loads(record.read_text()) == inputs:
        print(f"reusing {what} in {folder}", flush=True)
        return folder
    if resumable and started.exists() and json.loads(started.read_text()) == inputs:
        print(f"going on with {what} in {folder}, stopped before it was finished", flush=True)
    else:
        if folder.exists():
            print(f"{what} in {folder} was made from other inputs; making it again", flush=True)
            shutil.rmtree(folder)
        if resumable:
            folder.mkdir(parents=True)
            started.write_text(json.dumps(inputs, indent=2) + "\n")
    build()
    folder.mkdir(parents=True, exist_ok=True)
    record.write_text(json.dumps(inputs, indent=2) + "\n")
    started.unlink(missing_ok=True)
    return folder


def made_from(folder: Path) -> Any:
    """What a built folder was made from: the input that identifies it to what is built on it."""
    return json.loads((folder / MADE_FROM).read_text())


@dataclass(frozen=True)
class DatasetRecipe:
    """A dataset the scripted operator records and :func:`prepare_dataset` labels."""

    out: Path = DEFAULT_DATASET
    source: EpisodeSource = "arenas"
    """``arenas``: ``episodes`` arenas drawn from seeds ``first_seed`` on (one red target);
    ``suite``: ``episodes`` of each benchmark family, from the training seeds that neither
    benchmark split uses (:func:`litevla.sim.suite.training_episodes`), every colour named;
    ``suite_every_colour``: the same rooms and starts, each driven once under every colour
    (:func:`suite_arenas`)."""
    episodes: int = 80
    first_seed: int = 0
    other_colour_states: int = 0
    """States of the training episodes from which the operator is recorded again for
    :data:`OTHER_COLOUR_FRAMES_S`, each under a colour its episode did not name
    (:func:`~litevla.sim.dagger.other_colour_starts`; ``suite_every_colour`` only)."""
    record: RecordConfig = field(default_factory=lambda: RecordConfig(show_progress=False))
    prepare: PrepareConfig = field(default_factory=PrepareConfig)

    def __post_init__(self) -> None:
        check_choices(self)
        if self.other_colour_states and self.source != "suite_every_colour":
            raise ValueError(
                f"other_colour_states={self.other_colour_states} needs rooms whose split is "
                f"fixed at recording (source 'suite_every_colour'), not {self.source!r}"
            )


@dataclass(frozen=True)
class Recipe:
    """A policy: its dataset, its training, and ``dagger_rounds`` rounds of recovery episodes.

    Round k records ``recovery.count`` of the operator's episodes from the states that the
    policy of round k-1 visited in the dataset's training arenas, beside round k-1's episodes
    (the aggregate), and trains again. Each round's dataset and policy live beside the
    recipe's, named after the round (:meth:`round_dataset`, :meth:`round_run`); the last
    round's policy is ``train.out``.
    """

    dataset: DatasetRecipe = field(default_factory=DatasetRecipe)
    train: TrainConfig = field(default_factory=TrainConfig)
    """Its ``dataset`` is ``dataset.out`` (the last round's folder, with rounds)."""
    dagger_rounds: int = 0
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)
    rounds_seed: int | None = None
    """Seed of the rounds' fine-tunings, when the last one uses another (``train.seed``): a
    retraining on the same aggregated data."""

    def __post_init__(self) -> None:
        if self.train.dataset != self.dataset.out:
            raise ValueError(
                f"train.dataset {self.train.dataset} must be the recipe's dataset "
                f"{self.dataset.out}"
            )

    def round_dataset(self, k: int) -> Path:
        """The dataset of round ``k`` (0: the recorded one)."""
        out = self.dataset.out
        return out if k == 0 else out.with_name(f"{out.name}_dagger{k}")

    def round_run(self, k: int) -> Path:
        """The training run of round ``k``: ``train.out`` for the last round, else named after
        its dataset (``runs/train/sim_plan_dagger1``), so a recipe that stops at an earlier
        round (:meth:`up_to`) or retrains the last with another seed shares the rounds."""
        if k == self.dagger_rounds:
            return self.train.out
        return self.train.out.with_name(self.round_dataset(k).name)

    def round_seed(self, k: int) -> int:
        """The seed of round ``k``'s fine-tuning: ``train.seed`` for the last round, else
        ``rounds_seed`` where given."""
        if k == self.dagger_rounds or self.rounds_seed is None:
            return self.train.seed
        return self.rounds_seed

    def up_to(self, k: int) -> Recipe:
        """The recipe that stops after round ``k``: its policy is this one's round ``k``."""
        if k == self.dagger_rounds:
            return self
        train = replace(self.train, out=self.round_run(k), seed=self.round_seed(k))
        return replace(self, dagger_rounds=k, train=train, rounds_seed=None)


OTHER_COLOUR_FRAMES_S = 1.0
"""Sim seconds of frames the operator records from each other-colour state: the view it shared
with an episode under another colour, then the turn that tells them apart (labels for the
dataset's chunk horizon plus lookahead beyond)."""


def record_dataset_recipe(recipe: DatasetRecipe) -> None:
    """Record and prepare ``recipe.out`` (which must not exist)."""
    from litevla.data.prepare import prepare_dataset
    from litevla.sim.dagger import other_colour_starts, record_recoveries
    from litevla.sim.record import record_arenas

    if recipe.source == "arenas":
        seeds = range(recipe.first_seed, recipe.first_seed + recipe.episodes)
        arenas, meta_of = [(seed, seed) for seed in seeds], lambda seed: {}
    else:
        arenas, meta_of = suite_arenas(recipe)
    summary = record_arenas(recipe.out, arenas, recipe.record, meta_of)
    print(
        f"recorded {summary.frames} frames in {summary.episodes} episodes "
        f"({summary.successes} reached; {summary.frames_per_second:.0f} frames/s)",
        flush=True,
    )
    if recipe.other_colour_states:
        episodes, count = recipe.out / "episodes", recipe.other_colour_states
        starts = other_colour_starts(episodes, count, recipe.first_seed, recipe.record.sim)
        window = recipe.prepare.label_window_s
        made = record_recoveries(recipe.out, starts, OTHER_COLOUR_FRAMES_S, window, recipe.record)
        print(
            f"recorded {made.frames} frames from {made.episodes} states under another colour "
            f"({made.frames_per_second:.0f} frames/s)",
            flush=True,
        )
    print(prepare_dataset(recipe.out, recipe.prepare).summary(), flush=True)


def suite_arenas(
    recipe: DatasetRecipe,
) -> tuple[list[tuple[int, Any]], Callable[[int], dict[str, Any]]]:
    """The rooms of a ``suite`` or ``suite_every_colour`` dataset, with the meta.json fields
    of each seed: its family, so that its room can be drawn again.

    ``suite_every_colour`` drives every room and start once per colour. Its episodes begin
    with the same frame under four instructions and four labels, so that only the named
    colour tells them apart: a policy that ignores it is wrong three times in four (the
    benchmark's instruction swap, at training time). The four share one side of the split,
    drawn per room as :func:`~litevla.data.split.split_episodes` draws episodes, so no
    validation room is seen in training."""
    from litevla.data.split import split_episodes
    from litevla.sim.suite import COLOURS, family_of, training_episodes

    episodes = training_episodes(recipe.episodes)
    if recipe.source == "suite":
        return [(e.seed, e.arena) for e in episodes], lambda seed: {"family": family_of(seed)}
    arenas = [(e.seed, e.named(colour).arena) for e in episodes for colour in COLOURS]
    prepare = recipe.prepare
    rooms = split_episodes(
        [str(e.seed) for e in episodes], prepare.val_fraction, prepare.split_seed
    )
    side = {int(room): part for part, names in rooms.items() for room in names}
    return arenas, lambda seed: {"family": family_of(seed), "split": side[seed]}


def ensure_dataset(recipe: DatasetRecipe) -> Path:
    """The recorded and prepared dataset of ``recipe``, made unless current."""
    return built(recipe.out, to_json(recipe), lambda: record_dataset_recipe(recipe), "the dataset")


def dataset_sha256(dataset: Path) -> str:
    return json.loads((dataset / "manifest.json").read_text())["samples_sha256"]


def ensure_tiny_base(config: TrainConfig, accelerator: Any) -> Path:
    """The pre-trained tiny base in ``config.pretrain.out``, made unless current."""
    from litevla.training.tiny_base import pretrain_tiny_base

    inputs = to_json(config.pretrain)
    _single_process(accelerator, config.pretrain.out, inputs)
    build = lambda: pretrain_tiny_base(config, accelerator)  # noqa: E731
    return built(config.pretrain.out, inputs, build, "the pre-trained tiny base")


CENTRING_FRAMES = 64
"""Training frames the SmolLM2 base's connector is centred on
(:func:`~litevla.model.smolvlm.centre_connector`)."""


SMOLLM2_GROUNDING = GroundingConfig()
"""The SmolLM2 base's image-token grounding after centring
(:func:`~litevla.training.tiny_base.ground_image_tokens`)."""


def training_frames(dataset: Path, count: int) -> list[Any]:
    """``count`` RGB frames of a prepared dataset's training split (seeded)."""
    from litevla.data.split import split_frames

    return [frame for frame, _ in split_frames(dataset, "train", count)]


def ensure_smollm2_sim_base(config: TrainConfig, accelerator: Any) -> Path:
    """The SmolLM2 policy's base in :data:`SMOLLM2_SIM_BASE_DIR`, built from the tiny base
    (made first unless current) with its connector centred on ``config.dataset``'s training
    frames and its image tokens grounded on the tiny base's caption views, unless it was built
    from today's tiny base and dataset with today's grounding."""
    import torch

    from litevla.model.smolvlm import init_smollm2_sim
    from litevla.training.tiny_base import caption_views, ground_saved_base

    tiny_base = ensure_tiny_base(config, accelerator)
    inputs = {
        "tiny_base": made_from(tiny_base),
        "centred_on": dataset_sha256(config.dataset),
        "seed": config.seed,
        "grounding": to_json(SMOLLM2_GROUNDING),
    }
    _single_process(accelerator, SMOLLM2_SIM_BASE_DIR, inputs)

    def build() -> None:
        if config.threads:
            torch.set_num_threads(config.threads)
        frames = training_frames(config.dataset, CENTRING_FRAMES)
        init_smollm2_sim(SMOLLM2_SIM_BASE_DIR, tiny_base, frames, config.seed)
        captions = caption_views(tiny_base)
        ground_saved_base(SMOLLM2_SIM_BASE_DIR, captions, SMOLLM2_GROUNDING, config.seed)

    return built(SMOLLM2_SIM_BASE_DIR, inputs, build, "the SmolLM2 base")


def _single_process(accelerator: Any, folder: Path, inputs: Any) -> None:
    """Refuse a multi-process run whose ``folder`` is not current: every process would
    build it at once."""
    record = folder / MADE_FROM
    current = record.exists() and json.loads(record.read_text()) == inputs
    if accelerator.num_processes > 1 and not current:
        raise RuntimeError(
            f"{folder} is not built for this config; run `litevla train` once in a single "
            "process (it builds it first)"
        )


def base_for(config: TrainConfig, accelerator: Any) -> str:
    """The base ``config`` names: the tiny or SmolLM2 base, built here unless current, or a
    hub id or folder as given."""
    made = {TINY_BASE: ensure_tiny_base, SMOLLM2_SIM_BASE: ensure_smollm2_sim_base}
    return str(made[config.base](config, accelerator)) if config.base in made else config.base


def train_policy(config: TrainConfig) -> dict[str, Any]:
    """``litevla train --config``: the base ``config`` names (built unless current), then
    :func:`~litevla.training.train.train` on the prepared ``config.dataset``, always.
    Returns the training's metadata."""
    from accelerate import Accelerator

    from litevla.training.train import train

    accelerator = Accelerator(cpu=config.cpu)
    if config.dataset == DEFAULT_DATASET:
        with accelerator.main_process_first():  # the others then find it built
            ensure_dataset(DatasetRecipe())
    elif not (config.dataset / "samples.parquet").exists():
        raise FileNotFoundError(
            f"{config.dataset} is not a prepared dataset (no samples.parquet); record one with "
            f"`litevla sim record --out {config.dataset}` and run `litevla data prepare "
            f"{config.dataset}`, or train a recipe (`litevla train --recipe NAME`)"
        )
    return train(config, base_for(config, accelerator), accelerator)


def ensure_policy(config: TrainConfig) -> Path:
    """The training run of ``config`` on its prepared dataset, made unless current."""
    inputs = {"config": to_json(config), "dataset_samples_sha256": dataset_sha256(config.dataset)}
    build = lambda: train_policy(config)  # noqa: E731
    return built(config.out, inputs, build, "the fine-tuned policy", resumable=config.resume)


def ensure_round(recipe: Recipe, k: int, previous: Path) -> Path:
    """Round ``k``'s dataset: round k-1's episodes and the operator's recoveries from the
    states that ``previous`` (round k-1's run) visited, prepared."""
    from litevla.data.prepare import prepare_dataset
    from litevla.runtime import PolicyConfig, load_policy
    from litevla.sim.dagger import record_round

    earlier, out = recipe.round_dataset(k - 1), recipe.round_dataset(k)
    prepare = recipe.dataset.prepare
    # labelled as whole as the dataset's own episodes (recorded as they were: record_round)
    recovery = replace(recipe.recovery, label_window_s=prepare.label_window_s)

    def build() -> None:
        shutil.copytree(earlier / "episodes", out / "episodes")
        policy = load_policy(PolicyConfig(checkpoint=previous / "merged", threads=1))
        # the previous round's training arenas: none of the validation frames' rooms
        drives, made = record_round(out, policy, recovery, source=earlier)
        print(f"{previous} driven for recovery starts: {drives.summary()}", flush=True)
        print(f"recorded {made.episodes} recovery episodes, {made.frames} frames", flush=True)
        print(prepare_dataset(out, prepare).summary(), flush=True)

    inputs = {
        "episodes": made_from(earlier),
        "policy": made_from(previous),
        "recovery": to_json(recovery),
    }
    return built(out, inputs, build, f"DAgger round {k}'s dataset")


def build(recipe: Recipe) -> Path:
    """Every step of ``recipe`` that is not current, in order; returns the policy's run."""
    ensure_dataset(recipe.dataset)
    run = None
    for k in range(recipe.dagger_rounds + 1):
        if k:
            ensure_round(recipe, k, run)
        config = replace(
            recipe.train,
            dataset=recipe.round_dataset(k),
            out=recipe.round_run(k),
            seed=recipe.round_seed(k),
        )
        run = ensure_policy(config)
    return run


def default_policy() -> Path:
    """The embedded default run (``make train``, ``make demo``), built unless current."""
    return build(RECIPES["default"])


def _recipe(
    dataset: DatasetRecipe, out: str, train: TrainConfig | None = None, **fields: Any
) -> Recipe:
    """A recipe training ``train`` (the default config) on 2 threads, the thread count part of
    the recipe so that a retraining on 2 cores reproduces the shipped weights, and resuming:
    a training stopped anywhere goes on from its last saved state when run again."""
    train = TrainConfig() if train is None else train
    config = replace(train, dataset=dataset.out, out=RUNS / "train" / out, threads=2, resume=True)
    return Recipe(dataset=dataset, train=config, **fields)


PLAN_LABELS = PrepareConfig(chunk_horizon_s=3.0, plan_actions=2)
"""Plans of up to two actions within 3 s: a plan that outlasts two 1 s queries."""
SWEEP_LATENCIES_S = (0.0, 0.1, 0.25, 0.5, 1.0, 2.0, 2.5, 5.0, 11.0)
"""The latencies a slow policy meets, up to the paper's Raspberry Pi 4 (11 s)."""
SUITE_DATASET = DatasetRecipe(
    out=RUNS / "data" / "sim_suite",
    source="suite_every_colour",
    episodes=32,
    record=RecordConfig(
        sim=SuiteConfig().sim,
        operator=OperatorConfig(search_turn="left"),
        camera_hz=5.0,
        show_progress=False,
    ),
)
"""32 rooms and starts of each benchmark family, each driven under all four colours (512
episodes), frames at 5 Hz: the operator's episodes there run about three times as long as
the default arenas', and frames 0.1 s apart add little but training time. With one colour
per room (64 rooms per family) the tiny policy collided in 69 of 100 ``dev`` episodes; on
these rooms in 20-25, at the same success (docs/notes.md). The operator searches to the left
for a target out of view, a turn the camera can imitate, and those frames are never flipped
(``Sample.mirror_action``); the privileged shorter turn labelled an empty view left or right
by where the hidden target lay. No other-colour states (``other_colour_states``): 2000 of them
did not make the tiny policy read the colour, and it reached the target less often on ``dev``
(docs/notes.md)."""
PROBED_TINY_BASE = PretrainStageConfig(
    vision_steps=600, out=RUNS / "models" / "tiny-sim-pretrained-vision"
)
"""The tiny base the instruction policies start from (the tiny one, and the SmolLM2 one's
tower): its tower first learns where each colour is through the linear probe, which the
caption stage alone does not teach it (a fresh probe on the frozen caption-only tower places
11% of visible cylinders, on this one 67%: docs/notes.md). Its own folder, so the default
policy's tiny base stays as it is."""
SMOLLM2_TRAIN = TrainConfig(
    base=SMOLLM2_SIM_BASE,
    pretrain=PROBED_TINY_BASE,
    lora=LoraConfig(train_added_tokens=True),
    optim=OptimConfig(
        epochs=0.5,
        batch_size=8,
        lr=5e-4,
        warmup_steps=50,
        bf16_autocast=bool(bf16_flags(cpu_flags())),
    ),
    eval_batch_size=16,
)
"""SmolLM2-135M-Instruct's released weights behind the tiny base's tower: the paper's adapters
on the language model, the tower, connector and SmolVLM's added token rows in full. Half an
epoch of the rooms driven under every colour, the steps of one epoch of the former data (a
colour per room), not the paper's two epochs: those take about 4 h of 2 cores here, twice the
recipe's limit. Under bf16 autocast where the CPU has bf16 dot products (half the fp32 step
there, docs/notes.md), in fp32 where bf16 would be emulated; the choice is in the run's config,
so a run stopped on one kind of CPU starts again, not resumes, on the other."""

RECIPES: dict[str, Recipe] = {
    "default": _recipe(DatasetRecipe(), "tiny_sim"),
    "plan": _recipe(
        DatasetRecipe(out=RUNS / "data" / "sim_plan", prepare=PLAN_LABELS),
        "tiny_sim_plan",
        dagger_rounds=2,
        recovery=RecoveryConfig(count=150, latencies_s=SWEEP_LATENCIES_S),
    ),
    "instruction": _recipe(
        SUITE_DATASET,
        "tiny_suite",
        replace(TrainConfig(), pretrain=PROBED_TINY_BASE, optim=OptimConfig(epochs=1.5)),
    ),
    "instruction-smollm2": _recipe(SUITE_DATASET, "smollm2_suite", SMOLLM2_TRAIN),
}
"""The named recipes: ``default`` (the embedded policy, one action per answer), ``plan`` (the
slow-model policy: two-action plans within 3 s and two DAgger rounds of 150 recovery
episodes under the latencies it meets), ``instruction`` (the tiny policy on the benchmark's
four families and four colours) and ``instruction-smollm2`` (SmolLM2's real weights on the
same data)."""
