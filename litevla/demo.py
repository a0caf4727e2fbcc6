"""``make demo``: the paper's pipeline in miniature on the simulated TurtleBot.

Runs each stage that exists, reuses what an earlier run already built, and writes
``REPORT.md`` with figures. Stages that have not landed yet are listed as missing, not faked.
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd

from litevla.actions import VERBS

MISSING_STAGES = (
    ("pre-train the tiny SmolVLM base and LoRA-fine-tune it", "issue 4"),
    ("quantize (NF4 hybrid / NF4) and export to GGUF", "issue 5"),
    ("drive the simulated robot closed-loop through the ROS 2 nodes", "issue 6"),
)


def _stage(name: str) -> None:
    print(f"\n== {name}", flush=True)


def record_once(dataset: Path, episodes: int, seed: int) -> dict[str, float]:
    """Record the simulated teleop dataset unless a complete one with as many episodes exists."""
    summary_file = dataset / "record_summary.json"
    if summary_file.exists():
        summary = json.loads(summary_file.read_text())
        if summary["episodes"] == episodes and summary["seed"] == seed:
            print(f"reusing {dataset} ({summary['frames']} frames)")
            return summary
    from litevla.sim.record import RecordConfig, record_dataset

    partial = dataset.with_name(dataset.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    result = record_dataset(partial, episodes=episodes, seed=seed, config=RecordConfig())
    shutil.rmtree(dataset, ignore_errors=True)
    partial.rename(dataset)
    summary = {**asdict(result), "seed": seed}
    summary_file.write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def plot_class_balance(samples: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    counts = samples.groupby(["verb", "split"]).size().unstack(fill_value=0).reindex(VERBS)
    axis = counts.fillna(0).plot.bar(figsize=(6, 3.5), rot=0)
    axis.set_ylabel("frames")
    axis.set_title("Action classes per split (labels from teleop commands)")
    plt.tight_layout()
    plt.savefig(path, dpi=120)
    plt.close("all")


def plot_examples(dataset: Path, samples: pd.DataFrame, path: Path, per_class: int = 3) -> None:
    """A grid of training frames, a row per action class, titled with their labels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    verbs = [verb for verb in VERBS if (samples["verb"] == verb).any()]
    _, axes = plt.subplots(
        len(verbs), per_class, figsize=(2.2 * per_class, 2.3 * len(verbs)), squeeze=False
    )
    for row, verb in zip(axes, verbs, strict=True):
        chosen = samples[samples["verb"] == verb].sample(
            min(per_class, (samples["verb"] == verb).sum()), random_state=0
        )
        for axis, (_, sample) in zip(row, chosen.iterrows(), strict=False):
            axis.imshow(np.asarray(Image.open(dataset / sample["image"])))
            axis.set_title(sample["action"], fontsize=8)
        for axis in row:
            axis.axis("off")
    plt.tight_layout()
    plt.savefig(path, dpi=110)
    plt.close("all")


def plot_operator_trajectories(dataset: Path, path: Path, count: int = 8) -> None:
    """The scripted operator's paths in the first ``count`` recorded arenas."""
    from litevla.sim.plot import plot_trajectories
    from litevla.sim.world import SimConfig, make_arena

    panels = []
    for meta_file in sorted((dataset / "episodes").glob("episode_*/meta.json"))[:count]:
        meta = json.loads(meta_file.read_text())
        arena = make_arena(meta["seed"], SimConfig())
        panels.append((arena, meta["trajectory"], f"seed {meta['seed']}: {meta['outcome']}"))
    plot_trajectories(panels, path)


def run_demo(out: Path, episodes: int = 40, seed: int = 0) -> Path:
    """Run the existing stages into ``out`` and write ``out/REPORT.md``; returns its path."""
    from litevla.data.card import write_card
    from litevla.data.prepare import prepare_dataset

    out.mkdir(parents=True, exist_ok=True)
    dataset = out / "dataset"
    started = time.perf_counter()

    _stage(f"1/3 record {episodes} simulated teleop episodes (seed {seed})")
    recorded = record_once(dataset, episodes, seed)
    _stage("2/3 prepare: synchronise, label, resize, split 85:15 by episode")
    prepared = prepare_dataset(dataset)
    print(prepared.summary())
    _stage("3/3 data card and figures")
    card = write_card(dataset)
    samples = pd.read_parquet(dataset / "samples.parquet")
    plot_class_balance(samples, out / "class_balance.png")
    plot_examples(dataset, samples, out / "examples.png")
    plot_operator_trajectories(dataset, out / "operator_trajectories.png")
    print(f"wrote {card}")
    for stage, issue in MISSING_STAGES:
        print(f"not yet: {stage} ({issue})")

    shares = samples["verb"].value_counts(normalize=True).reindex(VERBS, fill_value=0.0)
    lines = [
        "# LiteVLA demo report",
        "",
        "Generated by `make demo` (`litevla demo`) on the simulated TurtleBot.",
        "",
        "## Stages",
        "",
        "| stage | state |",
        "| --- | --- |",
        f"| record {recorded['episodes']} episodes | done: {recorded['frames']} frames, "
        f"{recorded['frames_per_second']:.0f} frames/s; operator reached the target in "
        f"{recorded['successes']}/{recorded['episodes']} |",
        f"| prepare | done: {prepared.matched} labelled frames, {prepared.unmatched} unmatched, "
        f"{len(prepared.problems)} problems; split {prepared.split_episodes['train']}/"
        f"{prepared.split_episodes['val']} episodes |",
        f"| data card | done: `{card.relative_to(out)}` |",
        *(f"| {stage} | not yet ({issue}) |" for stage, issue in MISSING_STAGES),
        "",
        "## Dataset",
        "",
        "| class | share |",
        "| --- | --- |",
        *(f"| {verb} | {share:.1%} |" for verb, share in shares.items()),
        "",
        "![class balance](class_balance.png)",
        "",
        "![example frames](examples.png)",
        "",
        "Scripted operator (the teleop stand-in) in the first recorded arenas; the target is",
        "outlined in black:",
        "",
        "![operator trajectories](operator_trajectories.png)",
        "",
        f"Total wall time of this run: {time.perf_counter() - started:.0f} s.",
        "",
    ]
    report = out / "REPORT.md"
    report.write_text("\n".join(lines))
    print(f"\nwrote {report}")
    return report
