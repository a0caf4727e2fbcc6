"""Moving while reasoning: closed-loop success against query latency, per execution policy.

``python -m experiments.latency.run`` trains the tiny policy of every label setting in
``config.yaml`` (chunk horizon, actions per answer) that ``runs/`` lacks, drives each in the
held-out arenas at every latency under every execution policy (answers arrive ``latency_s`` sim
seconds after their frame, while the physics runs on), drives the scripted operator in the same
arenas as the baseline, saves ``runs/experiments/latency/results.json`` and writes
``RESULTS.md`` and ``latency.png`` here. ``--render-only`` rewrites those two from the saved
results.
"""

from __future__ import annotations

import json
import os
import shutil
import textwrap
import time
from collections.abc import Sequence
from dataclasses import replace
from datetime import UTC, datetime
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from experiments import sweep
from litevla.figures import saved_figure
from litevla.runs import EXPERIMENTS

if TYPE_CHECKING:
    from litevla.sim.robot import Pose

HERE = Path(__file__).resolve().parent
RESULTS = EXPERIMENTS / "latency" / "results.json"
CELLS = RESULTS.parent / "cells"
"""Each measurement, kept with the settings that made it."""
CHECKED_LATENCY_S = 1.0
"""The latency at which the recommended execution policy must keep the robot moving."""
SLOW_LATENCY_S = 2.5
"""The latency at which it must still collide no more often than with none."""


def policy_name(labels: dict[str, Any]) -> str:
    """A label setting's short name: ``h0.5`` (0.5 s chunks), ``h3_plan4`` (plans of up to 4
    actions within 3 s), ``h1_ahead1`` (1 s chunks labelled 1 s after their frame),
    ``h3_plan2_dagger150`` (with 150 recovery episodes)."""
    plan_actions, lookahead_s = labels.get("plan_actions", 1), labels.get("lookahead_s", 0)
    name = f"h{labels['chunk_horizon_s']:g}"
    name += f"_plan{plan_actions}" if plan_actions > 1 else ""
    name += f"_ahead{lookahead_s:g}" if lookahead_s else ""
    return name + (f"_dagger{labels['recoveries']}" if labels.get("recoveries") else "")


def default_policy_name() -> str:
    """The name of the default recipe's labels (one action per answer)."""
    from litevla.data.prepare import PrepareConfig

    return policy_name({"chunk_horizon_s": PrepareConfig().chunk_horizon_s})


def label_policy(labels: dict[str, Any], recovery: dict[str, Any]) -> Path:
    """The default recipe's merged policy with dataset labels ``labels`` (``PrepareConfig``
    fields, and ``recoveries``: a count of recovery episodes), trained when missing.

    The default labels give the default policy itself; others relabel the default dataset's
    episodes (a copy beside it) and fine-tune the same pre-trained base. With ``recoveries``
    the copy also holds that many of the operator's episodes from states the same labels'
    policy visited (:func:`recovery_starts` with the settings ``recovery``). The copy's
    ``recipe.json`` names what it was made from: other settings make it and its policy again.
    """
    from litevla.config import from_mapping
    from litevla.data.prepare import PrepareConfig, prepare_dataset
    from litevla.recipe import default_policy, ensure_default_dataset, train_policy
    from litevla.sim.record import record_recoveries
    from litevla.training.config import TrainConfig

    count = labels.get("recoveries", 0)
    without = {key: value for key, value in labels.items() if key != "recoveries"}
    prepare = from_mapping(PrepareConfig(), without)
    if prepare == PrepareConfig() and not count:
        return default_policy() / "merged"
    default = TrainConfig()
    horizon_s, plan_actions = prepare.chunk_horizon_s, prepare.plan_actions
    suffix = f"_horizon_{horizon_s:g}s" + (f"_plan{plan_actions}" if plan_actions > 1 else "")
    suffix += f"_lookahead_{prepare.lookahead_s:g}s" if prepare.lookahead_s else ""
    suffix += f"_dagger{count}" if count else ""
    dataset = default.dataset.with_name(default.dataset.name + suffix)
    out = default.out.with_name(default.out.name + suffix)
    recipe = {"labels": labels, "recovery": recovery if count else None}
    made_from = dataset / "recipe.json"
    if made_from.exists() and json.loads(made_from.read_text()) != recipe:
        print(f"{dataset} was made with other settings; making it and {out} again", flush=True)
        shutil.rmtree(dataset)
        shutil.rmtree(out, ignore_errors=True)
    if not (out / "merged" / "config.json").exists():
        if not (dataset / "samples.parquet").exists():
            starts = []
            if count:
                starts = recovery_starts(label_policy(without, recovery), count, recovery)
            ensure_default_dataset(default.dataset)
            shutil.rmtree(dataset, ignore_errors=True)
            shutil.copytree(default.dataset / "episodes", dataset / "episodes")
            if starts:
                window_s = prepare.chunk_horizon_s + prepare.lookahead_s
                made = record_recoveries(dataset, starts, recovery["duration_s"], window_s)
                print(f"recorded {made.episodes} recovery episodes, {made.frames} frames")
            print(prepare_dataset(dataset, prepare).summary())
            made_from.write_text(json.dumps(recipe, indent=2) + "\n")
        train_policy(replace(default, dataset=dataset, out=out))
    return out / "merged"


def training_arenas(dataset: Path) -> list[int]:
    """The arena seeds of a prepared dataset's training episodes (its ``manifest.json``)."""
    names = json.loads((dataset / "manifest.json").read_text())["split"]["train"]
    return sorted(
        json.loads((dataset / "episodes" / name / "meta.json").read_text())["seed"]
        for name in names
    )


def recovery_starts(
    checkpoint: Path, count: int, settings: dict[str, Any]
) -> list[tuple[int, Pose]]:
    """``count`` (arena seed, pose) pairs drawn from where ``checkpoint`` drove: the policy in
    the arenas of the default dataset's training split (none of the validation frames' arenas)
    under ``settings["execution"]``, each answer arriving after a latency drawn from
    ``settings["latencies_s"]``; :func:`draw_states` picks the poses."""
    from litevla.control import ExecutorConfig
    from litevla.runtime import PolicyConfig, load_policy
    from litevla.sim.evaluate import EvalConfig, evaluate
    from litevla.training.config import TrainConfig

    latencies = tuple(float(x) for x in settings["latencies_s"])
    executor = ExecutorConfig(execution=settings["execution"]).covering(max(latencies))
    config = EvalConfig(executor=executor, latency_s=latencies)
    policy = load_policy(PolicyConfig(backend="torch", checkpoint=checkpoint, threads=1))
    arenas = training_arenas(TrainConfig().dataset)
    report = evaluate(lambda sim: policy, arenas, config, progress=False)
    print(f"recovery starts from {checkpoint}: {report.summary()}", flush=True)
    drives = [(episode.seed, episode.trajectory) for episode in report.episodes]
    return draw_states(drives, config.ticks(settings["every_s"]), count, settings["seed"])


def draw_states(
    drives: list[tuple[int, Sequence[tuple[float, float, float]]]],
    every: int,
    count: int,
    seed: int,
) -> list[tuple[int, Pose]]:
    """``count`` (arena seed, pose) pairs at random, in drive order, from the poses every
    ``every`` ticks of each (arena seed, trajectory) drive, leaving out those still at the
    drive's start (where a slow policy waits for its first answer): the operator's own
    episodes start there already."""
    from litevla.sim.robot import Pose

    visited = []
    for seed, trajectory in drives:
        start = np.asarray(trajectory[0])
        for pose in trajectory[every::every]:
            if not np.allclose(pose, start, atol=1e-3):
                visited.append((seed, Pose(*pose)))
    if len(visited) < count:
        raise ValueError(
            f"the drives passed {len(visited)} states away from their start (one every {every} "
            f"ticks) in {len(drives)} arenas, fewer than the {count} recoveries asked for; "
            "lower the count or every_s"
        )
    rng = np.random.default_rng(seed)
    return [visited[i] for i in sorted(rng.choice(len(visited), count, replace=False))]


def _cell(report: Any) -> dict[str, Any]:
    return {
        "success_rate": report.success_rate,
        "collision_rate": report.collision_rate,
        "mean_time_to_target_s": report.mean_time_to_target_s,
        "mean_queries": report.mean_queries,
        "discarded": sum(e.discarded for e in report.episodes),
        "parse_failure_rate": report.parse_failure_rate,
        "times_s": {str(e.seed): e.time_to_target_s for e in report.episodes},
    }


def run(config_path: Path, names: list[str] | None = None) -> dict[str, Any]:
    """Every cell of the sweep; cells already in ``runs/`` for the same settings are reused, so
    processes given different policy ``names`` can share the work."""
    from litevla.config import from_mapping, to_json
    from litevla.control import ExecutorConfig
    from litevla.hardware import cpu_name
    from litevla.runtime import PolicyConfig, load_policy
    from litevla.sim.evaluate import EvalConfig, OraclePolicy

    config = yaml.safe_load(config_path.read_text())
    shared = from_mapping(EvalConfig(), config["eval"])
    seeds = range(config["first_seed"], config["first_seed"] + config["episodes"])
    at_once = replace(shared, executor=ExecutorConfig(execution="replace_on_arrival"))
    key = {"eval": to_json(at_once), "seeds": list(seeds)}
    operator = sweep.cached(
        CELLS / "operator.json",
        key,
        partial(_drive, OraclePolicy, seeds, at_once, "operator"),
    )
    results: dict[str, Any] = {"operator": operator, "policies": {}, "cells": []}
    recovery = {**config.get("recovery", {}), "latencies_s": config["latencies_s"]}
    for labels in config["policies"]:
        policy_id = policy_name(labels)
        if names and policy_id not in names:
            continue
        checkpoint = label_policy(labels, recovery)
        final = json.loads((checkpoint.parent / "metadata.json").read_text())["final"]
        results["policies"][policy_id] = {
            "labels": labels,
            "checkpoint": str(checkpoint),
            "exact_match": final["accuracy"],
            "verb_accuracy": final["verb_accuracy"],
        }
        policy = load_policy(PolicyConfig(backend="torch", checkpoint=checkpoint, threads=1))
        for execution in config["executions"]:
            for latency_s in config["latencies_s"]:
                executor = ExecutorConfig(execution=execution).covering(latency_s)
                cell_config = replace(shared, executor=executor, latency_s=(float(latency_s),))
                key = {"eval": to_json(cell_config), "seeds": list(seeds), "policy": final}
                name = f"{policy_id}_{execution}_{latency_s:g}"
                drive = partial(_drive, lambda sim, p=policy: p, seeds, cell_config, name)
                cell = sweep.cached(CELLS / f"{name}.json", key, drive)
                cell.update(policy=policy_id, execution=execution, latency_s=latency_s)
                results["cells"].append(cell)
    results["environment"] = {
        "cpu": cpu_name(),
        "cores": os.cpu_count(),
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "arenas": f"{seeds.start}-{seeds.stop - 1}",
        "default_execution": ExecutorConfig().execution,
    }
    if names is None:
        RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    return results


def _drive(make_policy: Any, seeds: range, config: Any, name: str) -> dict[str, Any]:
    from litevla.sim.evaluate import evaluate

    began = time.perf_counter()
    report = evaluate(make_policy, seeds, config, progress=False)
    print(f"{name}: {report.summary()}", flush=True)
    return {**_cell(report), "wall_s": time.perf_counter() - began}


def _cells(results: dict[str, Any], policy: str, execution: str) -> list[dict[str, Any]]:
    return [c for c in results["cells"] if c["policy"] == policy and c["execution"] == execution]


def recommended(results: dict[str, Any], policy: str) -> str:
    """The execution policy that passes the most of :func:`bars`, then has the most successes
    up to ``SLOW_LATENCY_S``, then the fewest collisions, then the shortest time to target."""

    def score(execution: str) -> tuple[float, float, float, float]:
        cells = [c for c in _cells(results, policy, execution) if c["latency_s"] <= SLOW_LATENCY_S]
        times = [c["mean_time_to_target_s"] or 60.0 for c in cells]
        return (
            -sum(holds for _, holds in bars(results, policy, execution)),
            -sum(c["success_rate"] for c in cells),
            sum(c["collision_rate"] for c in cells),
            sum(times),
        )

    executions = sorted({c["execution"] for c in results["cells"] if c["policy"] == policy})
    return min(executions, key=score)


def paired_times(cell: dict[str, Any], reference: dict[str, Any]) -> tuple[float, float] | None:
    """Mean times to target of ``cell`` and ``reference`` over the arenas both reached.

    A mean over each cell's own successes would compare different arenas: a policy that
    reaches a long arena only with latency would look slower for having reached it.
    """
    both = [
        (time_s, reference["times_s"][seed])
        for seed, time_s in cell["times_s"].items()
        if time_s is not None and reference["times_s"].get(seed) is not None
    ]
    if not both:
        return None
    return float(np.mean([t for t, _ in both])), float(np.mean([r for _, r in both]))


def bars(results: dict[str, Any], policy: str, execution: str) -> list[tuple[str, bool]]:
    """The checks of the moving-while-reasoning claim on one policy and execution policy.

    Time is compared with the scripted operator's, answering at once in the same arenas: the
    robot moving without latency. Not with the same policy at 0 s, since a policy that
    already stands still there (``stop_and_wait``) or was trained for a latency would pass by
    being slow everywhere, nor with the default policy at 0 s, which can dither for half a
    minute in an arena and so let a stop-and-go policy pass.
    """
    by_latency = {c["latency_s"]: c for c in _cells(results, policy, execution)}
    at_zero, checked = by_latency[0], by_latency[CHECKED_LATENCY_S]
    operator = results["operator"]
    times = paired_times(checked, operator)
    slow = by_latency.get(SLOW_LATENCY_S)
    return [
        (f"success at {CHECKED_LATENCY_S:g} s >= 80%", checked["success_rate"] >= 0.8),
        (
            f"episodes with a collision at {CHECKED_LATENCY_S:g} s <= the operator's",
            checked["collision_rate"] <= operator["collision_rate"],
        ),
        (
            f"time to target at {CHECKED_LATENCY_S:g} s <= 1.5x the operator's without latency "
            + (
                f"({times[0]:.1f} s against {times[1]:.1f} s, {times[0] / times[1]:.2f}x, over "
                "the arenas both reached)"
                if times
                else "(no arena both reached)"
            ),
            times is not None and times[0] <= 1.5 * times[1],
        ),
        (
            f"episodes with a collision at {SLOW_LATENCY_S:g} s <= at 0 s",
            slow is not None and slow["collision_rate"] <= at_zero["collision_rate"],
        ),
    ]


def plot(results: dict[str, Any], path: Path) -> None:
    policies = list(results["policies"])
    executions = sorted({c["execution"] for c in results["cells"]})
    rows = (
        ("success_rate", "success"),
        ("collision_rate", "episodes with a collision"),
        ("mean_time_to_target_s", "time to target (s)"),
    )
    operator = results["operator"]
    size = (3.2 * len(policies), 9)
    with saved_figure(
        path, dpi=100, nrows=3, ncols=len(policies), figsize=size, sharex=True, squeeze=False
    ) as (_, axes):
        for column, policy in enumerate(policies):
            for row, (key, label) in enumerate(rows):
                axis = axes[row][column]
                for execution in executions:
                    cells = _cells(results, policy, execution)
                    x = [max(c["latency_s"], 0.05) for c in cells]
                    axis.plot(x, [c[key] for c in cells], marker="o", label=execution)
                if operator[key] is not None:
                    axis.axhline(operator[key], color="grey", linestyle="--", label="operator")
                axis.set_xscale("log")
                axis.set_ylabel(label)
                if row == 0:
                    words = describe(results["policies"][policy]["labels"])
                    axis.set_title(f"{policy}: " + textwrap.fill(words, 30), fontsize=8)
                if row == len(rows) - 1:
                    axis.set_xlabel("latency (s; 0 drawn at 0.05)")
        axes[0][0].legend(fontsize=8)


def describe(labels: dict[str, Any]) -> str:
    """A label setting in words."""
    horizon_s, plan_actions = labels["chunk_horizon_s"], labels.get("plan_actions", 1)
    if plan_actions == 1:
        text = f"one action per answer, chunk horizon {horizon_s:g} s"
    else:
        text = f"plans of up to {plan_actions} actions, horizon {horizon_s:g} s"
    lookahead_s = labels.get("lookahead_s", 0)
    text += f", labelled {lookahead_s:g} s after the frame" if lookahead_s else ""
    count = labels.get("recoveries", 0)
    return text + (f", {count} recovery episodes" if count else "")


def _fmt(cell: dict[str, Any]) -> str:
    time_s = cell["mean_time_to_target_s"]
    time_text = "-" if time_s is None else f"{time_s:.1f} s"
    return f"{cell['success_rate']:.0%} / {cell['collision_rate']:.0%} / {time_text}"


def render(results: dict[str, Any]) -> Path:
    env = results["environment"]
    executions = sorted({c["execution"] for c in results["cells"]})
    operator = results["operator"]
    lines = [
        "# Latency: moving while reasoning (results)",
        "",
        f"Run on {env['date']}: {env['cpu']}, {env['cores']} cores; arenas {env['arenas']} "
        "(held out), sim time, deterministic. Each cell: success / episodes with a collision / "
        "mean time to target over the successful episodes. The scripted operator, answering at "
        f"once, in the same arenas: {_fmt(operator)}.",
        "",
    ]
    for name, policy in results["policies"].items():
        best = recommended(results, name)
        lines += [
            f"## {describe(policy['labels']).capitalize()} (`{name}`)",
            "",
            f"`{policy['checkpoint']}`: {policy['exact_match']:.1%} exact-match, "
            f"{policy['verb_accuracy']:.1%} verb accuracy on its validation frames. "
            f"Best execution policy (most checks passed, then most successes up to "
            f"{SLOW_LATENCY_S:g} s): `{best}`.",
            "",
            "| latency | " + " | ".join(executions) + " |",
            "| --- | " + " | ".join("---" for _ in executions) + " |",
        ]
        latencies = sorted({c["latency_s"] for c in results["cells"]})
        for latency in latencies:
            row = {
                c["execution"]: c
                for c in results["cells"]
                if c["policy"] == name and c["latency_s"] == latency
            }
            cells = " | ".join(_fmt(row[e]) if e in row else "-" for e in executions)
            lines.append(f"| {latency:g} s | {cells} |")
        checks = bars(results, name, best)
        lines += [
            "",
            "Checks on `"
            + best
            + "`: "
            + "; ".join(f"{name}: {'yes' if holds else 'NO'}" for name, holds in checks)
            + ".",
            "",
        ]
    lines += ["![latency](latency.png)", ""]
    plot(results, HERE / "latency.png")
    out = HERE / "RESULTS.md"
    out.write_text("\n".join(lines))
    return out


def main() -> None:
    sweep.main(
        __doc__.splitlines()[0],
        HERE / "config.yaml",
        RESULTS,
        run,
        render,
        "measure these policies only (names such as h0.5 or h3_plan4, to share the sweep "
        "between processes); a run without it collects every cell and writes the results",
    )


if __name__ == "__main__":
    main()
