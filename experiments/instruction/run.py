"""Instruction following: does the policy drive to the colour its instruction names?

``python -m experiments.instruction.run`` builds every recipe listed in ``config.yaml``
unless current (the SmolLM2-135M-Instruct policy and the tiny policy beside it, on the same
benchmark-family dataset: :data:`litevla.recipe.RECIPES`), drives each policy and the
scripted operator in the same held-out arenas once per target colour (dev arenas: the
benchmark's ``test`` split reports), saves ``runs/experiments/instruction/results.json``
and writes ``RESULTS.md`` here. Every policy answers at once (physics paused while it
thinks): this measures what it understands, not how fast; the wall seconds per query are
reported beside it. ``--render-only`` rewrites ``RESULTS.md`` from the saved results.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

import yaml

from experiments import sweep
from litevla.runs import EXPERIMENTS

HERE = Path(__file__).resolve().parent
RESULTS = EXPERIMENTS / "instruction" / "results.json"
CELLS = RESULTS.parent / "cells"
"""Each measurement, kept with the settings that made it."""


def run(config_path: Path, names: list[str] | None = None) -> dict[str, Any]:
    """Every recipe in ``config.yaml`` (or those ``names``); measurements
    already in ``runs/`` for the same policy and settings are reused, so processes given
    different ``names`` share the work. Only a run of every policy writes the results."""
    from litevla.config import from_mapping, to_json
    from litevla.hardware import environment
    from litevla.recipe import RECIPES, build
    from litevla.runtime import PolicyConfig, load_policy
    from litevla.sim.evaluate import EvalConfig
    from litevla.training.card import EVAL_DIR, write_model_card

    settings = yaml.safe_load(config_path.read_text())
    shared = from_mapping(EvalConfig(), settings["eval"])
    seeds = range(settings["first_seed"], settings["first_seed"] + settings["episodes"])
    results: dict[str, Any] = {"operator": {}, "policies": {}}
    for name in settings["recipes"]:
        if names and name not in names:
            continue
        train = RECIPES[name].train
        build(RECIPES[name])
        metadata = json.loads((train.out / "metadata.json").read_text())
        final = metadata["final"]
        policy = load_policy(PolicyConfig(backend="torch", checkpoint=train.out / "merged"))
        entry: dict[str, Any] = {
            "recipe": name,
            "run": str(train.out),
            "base": metadata["base"],
            "exact_match": final["accuracy"],
            "verb_accuracy": final["verb_accuracy"],
            "val_samples": final["samples"],
            "train_seconds": metadata["train_seconds"],
            "train_steps": final["step"],
            "train_threads": metadata["torch_threads"],
            "batch_size": train.optim.batch_size,
            "colours": {},
        }
        key = {"policy": final, "dataset": str(train.dataset)}
        measure = partial(exact_match_by_colour, train, settings["colours"])
        entry["exact_match_by_colour"] = sweep.cached(CELLS / f"{name}_val.json", key, measure)
        for colour in settings["colours"]:
            config = replace(shared, sim=replace(shared.sim, target_colours=(colour,)))
            key = {"eval": to_json(config), "seeds": list(seeds), "policy": final}
            out = train.out / EVAL_DIR / colour
            drive = partial(_drive, policy, seeds, out, config)
            cells = sweep.cached(CELLS / f"{name}_{colour}.json", key, drive)
            entry["colours"][colour], results["operator"][colour] = (
                cells["policy"],
                cells["operator"],
            )
        results["policies"][name] = entry
        print(f"updated {write_model_card(train.out)}")
    results["environment"] = environment() | {
        "arenas": f"{seeds.start}-{seeds.stop - 1}",
        "execution": shared.executor.execution,
    }
    if names is None:
        RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    return results


def exact_match_by_colour(train: Any, colours: list[str]) -> dict[str, list[float]]:
    """Teacher-forced exact-match and frame count on the validation frames whose instruction
    names each colour (a colour no validation episode seeks is left out)."""
    from litevla.model.loading import load_model
    from litevla.training.data import action_samples
    from litevla.training.train import score

    model, processor = load_model(train.out / "merged")
    samples = action_samples(train.dataset, "val")
    named = {c: [s for s in samples if f" {c} " in s.question] for c in colours}
    return {
        colour: [score(model, processor, picked, 16, False)["accuracy"], len(picked)]
        for colour, picked in named.items()
        if picked
    }


def _drive(policy: Any, seeds: range, out: Path, config: Any) -> dict[str, Any]:
    from litevla.sim.evaluate import compare_with_operator

    began = time.perf_counter()
    report, operator = compare_with_operator(policy, seeds, out, config)
    return {
        "policy": {**_cell(report), "wall_s": time.perf_counter() - began},
        "operator": _cell(operator),
    }


def _cell(report: Any) -> dict[str, Any]:
    queries = sum(e.queries for e in report.episodes)
    return {
        "success_rate": report.success_rate,
        "collision_rate": report.collision_rate,
        "mean_time_to_target_s": report.mean_time_to_target_s,
        "queries": queries,
        "policy_s_per_query": sum(e.policy_wall_s for e in report.episodes) / max(queries, 1),
    }


def _fmt(cell: dict[str, Any]) -> str:
    time_s = cell["mean_time_to_target_s"]
    time_text = "-" if time_s is None else f"{time_s:.1f} s"
    return f"{cell['success_rate']:.0%} / {cell['collision_rate']:.0%} / {time_text}"


def render(results: dict[str, Any]) -> Path:
    env = results["environment"]
    colours = list(results["operator"])
    header = "| | " + " | ".join(colours) + " | all |"
    rule = "| --- |" + " --- |" * (len(colours) + 1)

    def overall(cells: dict[str, dict[str, Any]]) -> str:
        rates = [cells[c]["success_rate"] for c in colours]
        collisions = [cells[c]["collision_rate"] for c in colours]
        return f"{sum(rates) / len(rates):.0%} / {sum(collisions) / len(collisions):.0%}"

    lines = [
        "# Instruction following on four colours (results)",
        "",
        f"Run on {env['date']}: {env['host']}; arenas {env['arenas']} "
        "(held out), each colour the target in the same arenas; sim time, deterministic, "
        f"`{env['execution']}`, every answer at once. Cells: success / episodes with a "
        "collision / mean time to target over the successful episodes ('all': success / "
        "collision over every colour).",
        "",
        header,
        rule,
        f"| scripted operator | {' | '.join(_fmt(results['operator'][c]) for c in colours)} "
        f"| {overall(results['operator'])} |",
    ]
    for name, policy in results["policies"].items():
        cells = " | ".join(_fmt(policy["colours"][c]) for c in colours)
        lines.append(f"| `{name}` | {cells} | {overall(policy['colours'])} |")
    lines += [
        "",
        "| policy | base | validation exact-match (verb) | per colour (frames) | training | s per "
        "query (torch fp32, wall) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name, policy in results["policies"].items():
        queries = sum(c["queries"] for c in policy["colours"].values())
        seconds = sum(c["policy_s_per_query"] * c["queries"] for c in policy["colours"].values())
        step_s = policy["train_seconds"] / policy["train_steps"]
        lines.append(
            f"| `{name}` | `{policy['base']}` | {policy['exact_match']:.1%} "
            f"({policy['verb_accuracy']:.1%}) on {policy['val_samples']} frames | "
            + ", ".join(
                f"{c} {a:.0%} ({n})" for c, (a, n) in policy["exact_match_by_colour"].items()
            )
            + " | "
            f"{policy['train_seconds'] / 60:.0f} min, {policy['train_steps']} steps of "
            f"{policy['batch_size']} ({step_s:.2f} s/step, {policy['train_threads']} threads) | "
            f"{seconds / max(queries, 1):.3f} |"
        )
    out = HERE / "RESULTS.md"
    out.write_text("\n".join(lines) + "\n")
    return out


def main() -> None:
    sweep.main(
        __doc__.splitlines()[0],
        HERE / "config.yaml",
        RESULTS,
        run,
        render,
        "measure these recipes only (such as instruction-smollm2, to share the work "
        "between processes); a run without it measures them all and writes the results",
    )


if __name__ == "__main__":
    main()
