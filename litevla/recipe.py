"""The default recipe: record the default dataset, build the tiny base, fine-tune the policy.

``litevla train`` (and so ``make train``) runs :func:`train_policy`, ``make demo`` runs
:func:`default_policy`. Each step makes what is missing and reuses what an earlier run made
with the same settings: the dataset is recorded again when its recipe changed, the tiny base
pre-trained again when its stage config changed, the policy trained again when its config or
dataset changed. The library functions they call do one job on what they are given:
:func:`~litevla.sim.record.record_dataset`, :func:`~litevla.data.prepare.prepare_dataset`,
:func:`~litevla.training.tiny_base.pretrain_tiny_base`,
:func:`~litevla.model.smolvlm.init_smollm2_sim` and :func:`~litevla.training.train.train`.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from litevla.config import to_json
from litevla.runs import DEFAULT_DATASET, SMOLLM2_SIM_BASE_DIR
from litevla.training.config import SMOLLM2_SIM_BASE, TINY_BASE, TrainConfig

DEFAULT_EPISODES = 80
DEFAULT_SEED = 0
"""The embedded default dataset: 80 scripted-teleop episodes in arenas 0-79."""


def default_dataset_recipe() -> dict[str, Any]:
    """Everything the default dataset's frames and labels follow from, as JSON values."""
    from litevla.data.prepare import PrepareConfig
    from litevla.sim.record import RecordConfig

    recipe = {
        "episodes": DEFAULT_EPISODES,
        "seed": DEFAULT_SEED,
        "record": RecordConfig(),
        "prepare": PrepareConfig(),
    }
    return to_json(recipe)


def ensure_default_dataset(root: Path) -> None:
    """Record and prepare the default simulated dataset at ``root`` unless it is prepared.

    Only the default location is built on demand, and rebuilt when it was made with other
    settings than today's defaults (its ``recipe.json``); any other dataset must be prepared
    by the user, so a typo in a path is an error rather than a silent recording.
    """
    from litevla.data.prepare import prepare_dataset
    from litevla.sim.record import record_dataset

    root = Path(root)
    recipe_file = root / "recipe.json"
    if (root / "samples.parquet").exists():
        if root != DEFAULT_DATASET:
            return
        if recipe_file.exists() and json.loads(recipe_file.read_text()) == default_dataset_recipe():
            return
        print(f"{root} was recorded with other settings than the defaults; recording it again")
        shutil.rmtree(root)
    if root != DEFAULT_DATASET:
        raise FileNotFoundError(
            f"{root} is not a prepared dataset (no samples.parquet); record one with "
            f"`litevla sim record --out {root}` and run `litevla data prepare {root}`"
        )
    partial = root.with_name(root.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    summary = record_dataset(partial, DEFAULT_EPISODES, DEFAULT_SEED)
    print(
        f"recorded {summary.frames} frames in {summary.episodes} episodes "
        f"({summary.frames_per_second:.0f} frames/s)"
    )
    (partial / "recipe.json").write_text(json.dumps(default_dataset_recipe(), indent=2) + "\n")
    partial.rename(root)
    print(prepare_dataset(root).summary())


def _built_once(
    folder: Path, stamp: Path, made_from: Any, build: Any, accelerator: Any, what: str
) -> Path:
    """``folder``, made by ``build()`` unless ``stamp`` says it was made from ``made_from``.
    Building runs in one process: a multi-process run needs ``folder`` to exist."""
    if stamp.exists() and json.loads(stamp.read_text()) == made_from:
        print(f"reusing {what} in {folder}")
        return folder
    if accelerator.num_processes > 1:
        raise RuntimeError(
            f"{what} in {folder} is not made for this config; run `litevla train` once in a "
            "single process (it makes it first)"
        )
    build()
    stamp.write_text(json.dumps(made_from, indent=2) + "\n")
    return folder


def ensure_tiny_base(config: TrainConfig, accelerator: Any) -> Path:
    """The pre-trained tiny base in ``config.pretrain.out``, built first unless it was built
    with today's ``config.pretrain``."""
    from litevla.training.tiny_base import pretrain_tiny_base

    stage = config.pretrain
    return _built_once(
        stage.out,
        stage.out / "pretrain_config.json",
        to_json(stage),
        lambda: pretrain_tiny_base(config, accelerator),
        accelerator,
        "the pre-trained tiny base",
    )


def ensure_smollm2_sim_base(config: TrainConfig, accelerator: Any) -> Path:
    """The SmolLM2 policy's base in :data:`SMOLLM2_SIM_BASE_DIR`, built from the tiny base
    (pre-trained first unless current) unless it was built from today's tiny base."""
    from litevla.model.smolvlm import init_smollm2_sim

    tiny_base = ensure_tiny_base(config, accelerator)
    return _built_once(
        SMOLLM2_SIM_BASE_DIR,
        SMOLLM2_SIM_BASE_DIR / "made_from.json",
        {"tiny_base": to_json(config.pretrain), "seed": config.seed},
        lambda: init_smollm2_sim(SMOLLM2_SIM_BASE_DIR, tiny_base, config.seed),
        accelerator,
        "the SmolLM2 base",
    )


def train_policy(config: TrainConfig) -> dict[str, Any]:
    """``litevla train``: the dataset and base ``config`` names, made when they are the
    defaults and missing, then :func:`~litevla.training.train.train`. Returns its metadata."""
    from accelerate import Accelerator

    from litevla.training.train import train

    accelerator = Accelerator(cpu=config.cpu)
    with accelerator.main_process_first():
        ensure_default_dataset(config.dataset)
    made = {TINY_BASE: ensure_tiny_base, SMOLLM2_SIM_BASE: ensure_smollm2_sim_base}
    base = str(made[config.base](config, accelerator)) if config.base in made else None
    return train(config, base, accelerator)


def default_policy() -> Path:
    """The embedded default run (``make train``): its folder, trained first unless a run with
    today's default config on today's default dataset exists there."""
    config = TrainConfig()
    ensure_default_dataset(config.dataset)
    dataset_sha = json.loads((config.dataset / "manifest.json").read_text())["samples_sha256"]
    wanted = to_json(config)
    metadata_file = config.out / "metadata.json"
    if metadata_file.exists():
        metadata = json.loads(metadata_file.read_text())
        if metadata["dataset_samples_sha256"] == dataset_sha and metadata["config"] == wanted:
            print(f"reusing the fine-tuned policy in {config.out}")
            return config.out
    train_policy(config)
    return config.out
