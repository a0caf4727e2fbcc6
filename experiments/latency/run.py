"""Moving while reasoning: closed-loop success against query latency, per execution policy.

``python -m experiments.latency.run`` builds the recipe of every label setting in
``config.yaml`` (chunk horizon, actions per answer, DAgger rounds; :func:`recipe_for`) unless
current, drives each in the
held-out arenas at every latency under every execution policy (answers arrive ``latency_s`` sim
seconds after their frame, while the physics runs on), drives the scripted operator in the same
arenas as the baseline, saves ``runs/experiments/latency/results.json`` and writes
``RESULTS.md`` and ``latency.png`` here. ``--render-only`` rewrites those two from the saved
results.
"""

from __future__ import annotations

import json
import textwrap
import time
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from experiments import sweep
from litevla.figures import saved_figure
from litevla.runs import EXPERIMENTS

HERE = Path(__file__).resolve().parent
RESULTS = EXPERIMENTS / "latency" / "results.json"
CELLS = RESULTS.parent / "cells"
"""Each measurement, kept with the settings that made it."""
CHECKED_LATENCY_S = 1.0
"""The latency at which the recommended execution policy must keep the robot moving."""
SLOW_LATENCY_S = 2.5
"""The latency at which it must still collide no more often than with none."""
CONFIRMED_LATENCIES_S = (0.0, CHECKED_LATENCY_S, SLOW_LATENCY_S)
"""The latencies that the checks of :func:`bars` read: those of a confirmation's cells."""


def policy_name(labels: dict[str, Any]) -> str:
    """A label setting's short name: ``h0.5`` (0.5 s chunks), ``h3_plan4`` (plans of up to 4
    actions within 3 s), ``h1_ahead1`` (1 s chunks labelled 1 s after their frame),
    ``h3_plan2_dagger150`` (with 150 recovery episodes), ``h3_plan2_dagger150x2`` (two rounds
    of 150), ``h3_plan2_dagger150x2_seed1`` (the last fine-tuning with seed 1)."""
    plan_actions, lookahead_s = labels.get("plan_actions", 1), labels.get("lookahead_s", 0)
    name = f"h{labels['chunk_horizon_s']:g}"
    name += f"_plan{plan_actions}" if plan_actions > 1 else ""
    name += f"_ahead{lookahead_s:g}" if lookahead_s else ""
    return name + _dagger_suffix(labels) + _seed_suffix(labels)


def _dagger_suffix(labels: dict[str, Any]) -> str:
    if not labels.get("recoveries"):
        return ""
    rounds = labels.get("rounds", 1)
    return f"_dagger{labels['recoveries']}" + (f"x{rounds}" if rounds > 1 else "")


def _seed_suffix(labels: dict[str, Any]) -> str:
    return f"_seed{labels['train_seed']}" if labels.get("train_seed") else ""


def first_training(labels: dict[str, Any]) -> dict[str, Any]:
    """The label setting without ``train_seed``: the policy that a retraining with another
    seed replicates, on the same dataset."""
    return {key: value for key, value in labels.items() if key != "train_seed"}


def _prepare_fields(labels: dict[str, Any]) -> dict[str, Any]:
    return {
        key: value
        for key, value in labels.items()
        if key not in ("recoveries", "rounds", "train_seed")
    }


def recipe_for(labels: dict[str, Any]) -> Any:
    """The recipe of a label setting (``PrepareConfig`` fields; ``recoveries``: recovery
    episodes per DAgger round and ``rounds``, one unless given; ``train_seed``: the last
    fine-tuning's seed, 0 unless given).

    The default labels are the ``default`` recipe and the ``plan`` labels the ``plan`` recipe
    up to its ``rounds``-th round (:meth:`~litevla.recipe.Recipe.up_to`), so the sweep measures
    the policies the library ships. Other labels get a recipe of their own, named by their
    settings, on the default arenas. A ``train_seed`` fine-tunes the same data again.
    """
    from litevla.config import from_mapping
    from litevla.data.prepare import PrepareConfig
    from litevla.recipe import RECIPES, Recipe

    prepare = from_mapping(PrepareConfig(), _prepare_fields(labels))
    count = labels.get("recoveries", 0)
    rounds = labels.get("rounds", 1) if count else 0
    plan, default = RECIPES["plan"], RECIPES["default"]
    if prepare == default.dataset.prepare and not count:
        recipe = default
    elif prepare == plan.dataset.prepare:
        if count and count != plan.recovery.count:
            raise ValueError(f"{labels}: the plan recipe records {plan.recovery.count} per round")
        recipe = replace(plan, dagger_rounds=max(rounds, plan.dagger_rounds)).up_to(rounds)
    else:
        if count:
            raise ValueError(f"{labels}: recovery rounds are the plan recipe's only")
        name = policy_name(labels).split("_seed")[0]
        dataset = replace(default.dataset, out=default.dataset.out.with_name(f"sim_{name}"))
        out = default.train.out.with_name(f"tiny_sim_{name}")
        train = replace(default.train, dataset=dataset.out, out=out)
        recipe = Recipe(dataset=dataset, train=train)
    if seed := labels.get("train_seed", 0):
        out = recipe.train.out.with_name(f"{recipe.train.out.name}_seed{seed}")
        train = replace(recipe.train, seed=seed, out=out)
        recipe = replace(recipe, train=train, rounds_seed=recipe.train.seed)
    return recipe


def label_policy(labels: dict[str, Any]) -> Path:
    """The merged policy of a label setting (:func:`recipe_for`), built unless current."""
    from litevla.recipe import build

    return build(recipe_for(labels)) / "merged"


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
    processes given different policy ``names`` can share the work. A run of every policy then
    drives the one that supports the claim best (:func:`claim_policy`) again in the arenas of
    ``confirm_first_seeds``, at 0 s and at the checked latencies (:func:`confirm`)."""
    from litevla.config import from_mapping
    from litevla.control import ExecutorConfig
    from litevla.hardware import environment
    from litevla.runtime import PolicyConfig, load_policy
    from litevla.sim.evaluate import EvalConfig

    config = yaml.safe_load(config_path.read_text())
    shared = from_mapping(EvalConfig(), config["eval"])
    seeds = range(config["first_seed"], config["first_seed"] + config["episodes"])
    results: dict[str, Any] = {"operator": _operator(shared, seeds), "policies": {}, "cells": []}
    policies = {}
    for labels in config["policies"]:
        policy_id = policy_name(labels)
        if names and policy_id not in names:
            continue
        checkpoint = label_policy(labels)
        final = json.loads((checkpoint.parent / "metadata.json").read_text())["final"]
        results["policies"][policy_id] = {
            "labels": labels,
            "checkpoint": str(checkpoint),
            "exact_match": final["accuracy"],
            "verb_accuracy": final["verb_accuracy"],
        }
        policy = load_policy(PolicyConfig(backend="torch", checkpoint=checkpoint, threads=1))
        policies[policy_id] = (policy, final)
        for execution in config["executions"]:
            for latency_s in config["latencies_s"]:
                cell = _measure(policy_id, policies[policy_id], execution, latency_s, shared, seeds)
                results["cells"].append(cell)
    results["environment"] = environment() | {
        "arenas": _arenas(seeds),
        "default_execution": ExecutorConfig().execution,
    }
    if names is None:
        policy_id, execution, _ = claim_policy(results)
        count = config["episodes"]
        results["confirmations"] = [
            confirm(policy_id, policies[policy_id], execution, shared, range(first, first + count))
            for first in config.get("confirm_first_seeds", [])
        ]
        RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    return results


def confirm(
    policy_id: str,
    policy: tuple[Any, dict[str, Any]],
    execution: str,
    shared: Any,
    seeds: range,
) -> dict[str, Any]:
    """The operator and one policy under one execution policy at 0 s and at the checked
    latencies in other arenas: results of their own, for :func:`bars`."""
    suffix = f"_arenas{seeds.start}"
    cells = [
        _measure(policy_id, policy, execution, x, shared, seeds, suffix)
        for x in CONFIRMED_LATENCIES_S
    ]
    operator = _operator(shared, seeds, suffix)
    return {"arenas": _arenas(seeds), "operator": operator, "cells": cells}


def _arenas(seeds: range) -> str:
    return f"{seeds.start}-{seeds.stop - 1}"


def _operator(shared: Any, seeds: range, suffix: str = "") -> dict[str, Any]:
    """The scripted operator answering at once: the robot moving without latency."""
    from litevla.config import to_json
    from litevla.control import ExecutorConfig
    from litevla.sim.evaluate import OraclePolicy

    at_once = replace(shared, executor=ExecutorConfig(execution="replace_on_arrival"))
    key = {"eval": to_json(at_once), "seeds": list(seeds)}
    name = "operator" + suffix
    return sweep.cached(
        CELLS / f"{name}.json", key, partial(_drive, OraclePolicy, seeds, at_once, name)
    )


def _measure(
    policy_id: str,
    policy: tuple[Any, dict[str, Any]],
    execution: str,
    latency_s: float,
    shared: Any,
    seeds: range,
    suffix: str = "",
) -> dict[str, Any]:
    """One cell: ``policy`` (the loaded policy and its final metrics) in ``seeds``, saved
    under a name that ends in ``suffix``."""
    from litevla.config import to_json
    from litevla.control import ExecutorConfig

    loaded, final = policy
    executor = ExecutorConfig(execution=execution).covering(latency_s)
    config = replace(shared, executor=executor, latency_s=(float(latency_s),))
    key = {"eval": to_json(config), "seeds": list(seeds), "policy": final}
    name = f"{policy_id}_{execution}_{latency_s:g}{suffix}"
    drive = partial(_drive, lambda sim: loaded, seeds, config, name)
    cell = sweep.cached(CELLS / f"{name}.json", key, drive)
    return {**cell, "policy": policy_id, "execution": execution, "latency_s": latency_s}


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


def missed_checks(results: dict[str, Any], policy: str, execution: str) -> list[str]:
    """The checks of :func:`bars` that ``policy`` under ``execution`` did not hold."""
    return [check for check, holds in bars(results, policy, execution) if not holds]


def claim_policy(results: dict[str, Any]) -> tuple[str, str, list[str]]:
    """The policy that supports the moving-while-reasoning claim best, its recommended
    execution policy and the checks of :func:`bars` it missed: the most checks held, then the
    most success at the slowest latency, then the fewest collisions there. Chosen among first
    trainings: a retraining with another seed (:func:`retrainings`) tests the choice and is
    not a candidate, or the claim would rest on the luckiest seed."""

    def support(name: str) -> tuple[tuple[int, float, float], str, list[str]]:
        execution = recommended(results, name)
        missed = missed_checks(results, name, execution)
        by_latency = {c["latency_s"]: c for c in _cells(results, name, execution)}
        slowest = by_latency[max(by_latency)]
        rank = (-len(missed), slowest["success_rate"], -slowest["collision_rate"])
        return rank, execution, missed

    firsts = [n for n, p in results["policies"].items() if not p["labels"].get("train_seed")]
    supports = {name: support(name) for name in firsts}
    best = max(supports, key=lambda name: supports[name][0])
    return best, supports[best][1], supports[best][2]


def retrainings(results: dict[str, Any], policy: str) -> list[str]:
    """The policies that fine-tune ``policy``'s dataset again with another seed."""
    labels = results["policies"][policy]["labels"]
    return [
        name
        for name, other in results["policies"].items()
        if other["labels"].get("train_seed") and first_training(other["labels"]) == labels
    ]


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
    count, rounds = labels.get("recoveries", 0), labels.get("rounds", 1)
    if rounds > 1:
        text += f", {rounds} rounds of {count} recovery episodes"
    elif count:
        text += f", {count} recovery episodes"
    seed = labels.get("train_seed", 0)
    return text + (f", fine-tuned again with seed {seed}" if seed else "")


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
        f"Run on {env['date']}: {env['host']}; arenas {env['arenas']} "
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
    lines += _retrainings(results)
    lines += _confirmations(results)
    lines += ["![latency](latency.png)", ""]
    plot(results, HERE / "latency.png")
    out = HERE / "RESULTS.md"
    out.write_text("\n".join(lines))
    return out


def _retrainings(results: dict[str, Any]) -> list[str]:
    """The claim's policy beside its fine-tunings with other seeds, in the sweep's arenas."""
    best, execution, _ = claim_policy(results)
    names = [best, *retrainings(results, best)]
    if len(names) == 1:
        return []
    latencies = CONFIRMED_LATENCIES_S
    lines = [
        "## Fine-tuning seeds",
        "",
        f"The policy that supports the claim best, `{best}` under `{execution}`, beside its "
        "last fine-tuning again with another seed on the same dataset (the same recovery "
        "episodes: they came from the first training's rounds), arenas "
        f"{results['environment']['arenas']}.",
        "",
        "| policy | seed | exact-match | "
        + " | ".join(f"{x:g} s" for x in latencies)
        + " | checks |",
        "| --- | --- | --- | " + " | ".join("---" for _ in latencies) + " | --- |",
    ]
    for name in names:
        policy = results["policies"][name]
        by_latency = {c["latency_s"]: c for c in _cells(results, name, execution)}
        cells = " | ".join(_fmt(by_latency[x]) if x in by_latency else "-" for x in latencies)
        verdict = _verdict(missed_checks(results, name, execution))
        seed = policy["labels"].get("train_seed", 0)
        lines.append(f"| `{name}` | {seed} | {policy['exact_match']:.1%} | {cells} | {verdict} |")
    return [*lines, ""]


def _verdict(missed: list[str]) -> str:
    return "missed: " + "; ".join(missed) if missed else "every check held"


def _confirmations(results: dict[str, Any]) -> list[str]:
    """The claim's policy driven again in other arenas, one row per set of arenas."""
    others = results.get("confirmations", [])
    if not others:
        return []
    policy, execution = others[0]["cells"][0]["policy"], others[0]["cells"][0]["execution"]
    latencies = [c["latency_s"] for c in others[0]["cells"]]
    lines = [
        "## Other arenas",
        "",
        f"The policy that supports the claim best, `{policy}` under `{execution}`, driven again "
        "in arenas the sweep never used, beside the operator answering at once.",
        "",
        "| arenas | operator | " + " | ".join(f"{x:g} s" for x in latencies) + " | checks |",
        "| --- | --- | " + " | ".join("---" for _ in latencies) + " | --- |",
    ]
    for other in others:
        cells = " | ".join(_fmt(c) for c in other["cells"])
        verdict = _verdict(missed_checks(other, policy, execution))
        lines.append(f"| {other['arenas']} | {_fmt(other['operator'])} | {cells} | {verdict} |")
    return [*lines, ""]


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
