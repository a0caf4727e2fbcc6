"""``make demo``: the paper's pipeline in miniature on the simulated TurtleBot.

Records and prepares the simulated teleop dataset, pre-trains and LoRA-fine-tunes the tiny
policy, drives it on a stated part of the benchmark's ``dev`` split beside the trivial
baselines, exports it to GGUF and drives that edge policy on the same episodes and through the
ROS 2 nodes. Reuses what an earlier run already built (dataset, pre-trained base, fine-tuned
policy) and writes ``REPORT.md`` with figures.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from litevla.actions import VERBS
from litevla.figures import saved_figure
from litevla.runs import DEFAULT_DATASET, EDGE_EXPORT

BENCHMARK_PER_FAMILY = 5
"""The first episodes of each family of the benchmark's ``dev`` split that the demo drives:
enough to show the harness and the baselines, too few for a figure to report (that is
``experiments/benchmark``, on ``test``)."""
WORKERS = 2
"""Processes driving the benchmark's episodes (each loads the policy once)."""
ROS_ARENA = 1000
"""A held-out arena of the default task (teleop data uses seeds 0-79) for the ROS 2 loop."""
AGREEMENT_FRAMES = 200
ROS_SECONDS = 30.0


def _stage(name: str) -> None:
    print(f"\n== {name}", flush=True)


def plot_class_balance(samples: pd.DataFrame, path: Path) -> None:
    counts = samples.groupby(["verb", "split"]).size().unstack(fill_value=0).reindex(VERBS)
    with saved_figure(path, figsize=(6, 3.5)) as (_, axis):
        counts.fillna(0).plot.bar(ax=axis, rot=0)
        axis.set_ylabel("frames")
        axis.set_title("Action classes per split (labels from teleop commands)")


def plot_examples(dataset: Path, samples: pd.DataFrame, path: Path, per_class: int = 3) -> None:
    """A grid of training frames, a row per action class, titled with their labels."""
    from PIL import Image

    verbs = [verb for verb in VERBS if (samples["verb"] == verb).any()]
    size = (2.2 * per_class, 2.3 * len(verbs))
    with saved_figure(
        path, dpi=110, nrows=len(verbs), ncols=per_class, figsize=size, squeeze=False
    ) as (_, axes):
        for row, verb in zip(axes, verbs, strict=True):
            chosen = samples[samples["verb"] == verb].sample(
                min(per_class, (samples["verb"] == verb).sum()), random_state=0
            )
            for axis, (_, sample) in zip(row, chosen.iterrows(), strict=False):
                axis.imshow(np.asarray(Image.open(dataset / sample["image"])))
                axis.set_title(sample["action"], fontsize=8)
            for axis in row:
                axis.axis("off")


def plot_confusion(confusion: dict[str, dict[str, int]], path: Path) -> None:
    rows = [verb for verb in confusion if sum(confusion[verb].values())]
    columns = list(next(iter(confusion.values())))
    counts = np.array([[confusion[r][c] for c in columns] for r in rows])
    with saved_figure(path, figsize=(6, 4)) as (_, axis):
        axis.imshow(counts / counts.sum(axis=1, keepdims=True), cmap="Blues", vmin=0, vmax=1)
        for (i, j), value in np.ndenumerate(counts):
            axis.text(j, i, str(value), ha="center", va="center", fontsize=8)
        axis.set_xticks(range(len(columns)), columns, rotation=30)
        axis.set_yticks(range(len(rows)), rows)
        axis.set_xlabel("predicted verb")
        axis.set_ylabel("labelled verb")
        axis.set_title("Validation confusion (held-out episodes)")


def _size_mb(folder: Path) -> float:
    return sum(f.stat().st_size for f in folder.glob("*.safetensors")) / 1e6


def _agreement(reference: Any, other: Any, dataset: Path) -> float:
    """Share of validation frames on which two policies give the same answer text."""
    from litevla.data.split import split_frames

    frames = split_frames(dataset, "val", AGREEMENT_FRAMES)
    return float(np.mean([reference.predict(*f).text == other.predict(*f).text for f in frames]))


def _seconds_per_query(rows: list[dict[str, Any]]) -> float:
    """The policy's mean wall seconds per query over its runs."""
    policy = [r for r in rows if r["driver"] == "policy"]
    return sum(r["policy_wall_s"] for r in policy) / max(1, sum(r["queries"] for r in policy))


def run_demo(out: Path) -> Path:
    """Run the existing stages, write ``out/REPORT.md`` with figures; returns its path."""
    from litevla.data.card import write_card
    from litevla.data.prepare import prepare_dataset
    from litevla.edge.export import ExportConfig, export_gguf, gguf_bytes
    from litevla.recipe import RECIPES, default_policy, ensure_dataset
    from litevla.ros.loop import run_loop
    from litevla.ros.loop import summarize as summarize_loop
    from litevla.runtime import PolicyConfig, load_policy
    from litevla.sim.benchmark import (
        BASELINES,
        BenchmarkConfig,
        run_suite,
        success_text,
        summarize,
        write_results,
    )
    from litevla.sim.suite import split_episodes
    from litevla.training.card import write_model_card

    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    _stage(f"1/6 record + prepare the simulated teleop dataset ({DEFAULT_DATASET})")
    ensure_dataset(RECIPES["default"].dataset)
    prepared = prepare_dataset(DEFAULT_DATASET)  # cheap and idempotent: same samples hash
    print(prepared.summary())
    manifest = json.loads((DEFAULT_DATASET / "manifest.json").read_text())
    samples = pd.read_parquet(DEFAULT_DATASET / "samples.parquet")
    metas = [
        json.loads(path.read_text())
        for path in sorted((DEFAULT_DATASET / "episodes").glob("*/meta.json"))
    ]
    _stage("2/6 data card and figures")
    card = write_card(DEFAULT_DATASET)
    plot_class_balance(samples, out / "class_balance.png")
    plot_examples(DEFAULT_DATASET, samples, out / "examples.png")
    print(f"wrote {card}")

    _stage("3/6 pre-train the tiny SmolVLM base, LoRA-fine-tune it on actions")
    run = default_policy()
    metadata = json.loads((run / "metadata.json").read_text())
    final = metadata["final"]
    plot_confusion(final["confusion"], out / "confusion.png")

    per_family = f"first {BENCHMARK_PER_FAMILY} per family of the benchmark's dev split"
    _stage(f"4/6 closed loop on the {per_family}, beside the baselines (torch fp32)")
    episodes = split_episodes("dev", episodes=BENCHMARK_PER_FAMILY)
    benchmark_config = BenchmarkConfig()
    torch_rows = run_suite(str(run / "merged"), episodes, benchmark_config, workers=WORKERS)
    write_model_card(run)

    _stage("5/6 export to GGUF (Q4_0 text model, FP32 output, F16 mmproj) and drive it")
    export_gguf(run / "merged", EDGE_EXPORT, ExportConfig())
    policy = load_policy(PolicyConfig(checkpoint=run / "merged"))
    edge = load_policy(PolicyConfig(backend="gguf", checkpoint=EDGE_EXPORT))
    agreement = _agreement(policy, edge, DEFAULT_DATASET)
    gguf_rows = run_suite(
        str(EDGE_EXPORT), episodes, benchmark_config, workers=WORKERS, with_baselines=False
    )
    print(f"GGUF vs torch fp32 on {AGREEMENT_FRAMES} validation frames: {agreement:.1%} agree")
    benchmark = out / "benchmark"
    for name, rows, spec, backend in (
        ("torch", torch_rows, run / "merged", "torch"),
        ("gguf", gguf_rows, EDGE_EXPORT, "gguf"),
    ):
        write_results(
            rows,
            benchmark / f"{name}.json",
            spec=str(spec),
            backend=backend,
            episodes_label=per_family,
            split="dev",
            config=benchmark_config,
            latency_s=(0.0,),
        )
    drivers = summarize(torch_rows)
    learned, edge_run = drivers["policy"]["overall"], summarize(gguf_rows)["policy"]["overall"]

    _stage(f"6/6 the GGUF policy driving the simulated robot through ROS 2 ({ROS_SECONDS:.0f} s)")
    loop = run_loop("gguf", EDGE_EXPORT, ROS_SECONDS, seed=ROS_ARENA, domain_id=62)
    ros = summarize_loop(loop)
    status = loop["final_status"]
    print(json.dumps(ros | {"reached_target": status.get("reached_target")}, indent=1))

    shares = samples["verb"].value_counts(normalize=True).reindex(VERBS, fill_value=0.0)
    successes = sum(meta.get("success", False) for meta in metas)

    lines = [
        "# LiteVLA demo report",
        "",
        "Generated by `make demo` (`litevla demo`) on the simulated TurtleBot. The policy is the",
        "project's tiny SmolVLM-architecture model (pre-trained on simulator captions, since no",
        "pretrained SmolVLM can be downloaded offline), fine-tuned with the paper's LoRA adapters",
        "on its text model while its vision tower and connector train in full.",
        "",
        "## Figures that matter",
        "",
        "| figure | value |",
        "| --- | --- |",
        f"| validation exact-match action accuracy | {final['accuracy']:.1%} |",
        f"| validation verb accuracy | {final['verb_accuracy']:.1%} |",
        f"| outputs that do not parse (unconstrained greedy) | {final['parse_failure_rate']:.1%} |",
        f"| closed-loop success, {per_family} | {success_text(learned)}; baselines on the same "
        "episodes: "
        + ", ".join(
            f"{name} {success_text(drivers[name]['overall'], counts=False)}" for name in BASELINES
        )
        + " |",
        f"| episodes with a collision | {learned['collision_rate']:.0%} "
        f"(operator: {drivers['operator']['overall']['collision_rate']:.0%}) |",
        f"| policy latency per query, torch fp32 | {_seconds_per_query(torch_rows):.3f} s |",
        f"| merged weights on disk (fp32 safetensors) | {_size_mb(run / 'merged'):.1f} MB |",
        f"| GGUF Q4_0 hybrid + F16 mmproj on disk | {gguf_bytes(EDGE_EXPORT) / 1e6:.1f} MB |",
        f"| GGUF answers equal to torch fp32 ({AGREEMENT_FRAMES} validation frames) | "
        f"{agreement:.1%} |",
        f"| closed-loop success with the GGUF policy, same episodes | {success_text(edge_run)}, "
        f"{_seconds_per_query(gguf_rows):.3f} s per query |",
        f"| ROS 2 loop (sim bridge + `litevla-infer`, GGUF), default-task arena {ROS_ARENA} | "
        f"{'reached' if status.get('reached_target') else 'not reached'} in "
        f"{loop['wall_s']:.0f} s; "
        f"{ros['queries_per_s']:.1f} queries/s; camera to /cmd_vel "
        f"{ros['to_cmd_ms_median']:.0f} ms median; control {ros['control_rate_hz']:.2f} Hz, "
        f"p99 jitter {ros['jitter_ms_p99']:.2f} ms |",
        "",
        "## Stages",
        "",
        "| stage | state |",
        "| --- | --- |",
        f"| record | done: {len(metas)} episodes, {len(samples)} labelled frames; operator reached "
        f"the target in {successes}/{len(metas)} |",
        f"| prepare | done: {prepared.sync.matched} matched, {prepared.sync.unmatched} "
        f"unmatched, {len(prepared.problems)} problems; split "
        f"{prepared.split_episodes['train']}/{prepared.split_episodes['val']} episodes by "
        f"seed {manifest['split']['seed']} |",
        f"| data card | done: `{card}` |",
        f"| train | done: `{run}` ({metadata['train_seconds']} s LoRA stage) |",
        f"| benchmark ({per_family}) | done: `{benchmark}` (per-run rows, tables) |",
        f"| GGUF export + edge backend | done: `{EDGE_EXPORT}` |",
        "| ROS 2 loop | done (numbers above) |",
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
        "## Policy",
        "",
        "![confusion](confusion.png)",
        "",
        "The default policy is trained on the default task (the red cylinder, in view); the "
        "benchmark names any of four colours and starts some episodes with the target out of "
        "view, so it scores what a red-only policy can. The reported figures are on the "
        "benchmark's `test` split: `experiments/benchmark/RESULTS.md`.",
        "",
        f"Total wall time of this run: {time.perf_counter() - started:.0f} s.",
        "",
    ]
    report = out / "REPORT.md"
    report.write_text("\n".join(lines))
    print(f"\nwrote {report}")
    return report
