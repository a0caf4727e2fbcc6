"""``litevla eval suite``: a policy on the benchmark's episodes, beside the trivial baselines.

Every episode is run by the same closed-loop harness (:func:`~litevla.sim.evaluate.
evaluate_episode`) for the policy and for three baselines:

- ``baseline:stop`` stops at once: what a figure is worth when no episode needs a move.
- ``baseline:nearest``: the scripted operator driving to the nearest cylinder in view at the
  start (the nearest of all where none is), whatever the instruction: privileged and
  colour-blind, what a policy scores that plans but does not read.
- ``baseline:operator``: the scripted operator with the true target: the upper bound, and the
  reference path and time for SPL and the time ratio.

The baselines answer at once (latency 0) under the same executor; the policy answers at the
latency asked for. On ``choose``, each start is also run with every other colour named (the
instruction-swap control). Results are a JSONL row per run, ``results.json`` and a markdown
table; a run on the ``test`` split appends one line to the committed :data:`TEST_LOG`.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import math
import os
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from datetime import UTC, datetime
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from litevla.config import to_json
from litevla.control import ExecutorConfig
from litevla.hardware import git_revision, host_id
from litevla.shipped import folder_sha256
from litevla.sim.evaluate import (
    ConstantPolicy,
    EpisodeEval,
    EvalConfig,
    OraclePolicy,
    PolicyFactory,
    evaluate_episode,
)
from litevla.sim.robot import TurtleBotSim
from litevla.sim.suite import (
    COLOURS,
    FAMILIES,
    SUITE_VERSION,
    Episode,
    SuiteConfig,
)
from litevla.sim.world import SimConfig, visible, zone_gaps

BASELINES = ("stop", "nearest", "operator")
BASELINE_PREFIX = "baseline:"
TEST_LOG = Path("experiments/benchmark/test_log.jsonl")
"""One line per evaluation on the ``test`` split: how often ``test`` was looked at."""
REPORTED_RESULTS = Path("experiments/benchmark/results")
"""The committed results the README and the model cards report (``experiments/benchmark``)."""


@dataclass(frozen=True)
class BenchmarkConfig:
    """How each benchmark episode is run and judged (the latency comes per run)."""

    suite: SuiteConfig = field(default_factory=SuiteConfig)
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)
    time_limit_s: float = 60.0
    """Sim seconds before an episode ends as a timeout: 1.6 times the operator's longest
    episode on ``dev`` (37.5 s, a search with a detour). Raise it for a slow policy."""
    stall_s: float = 5.0
    """An episode stopped (under a predicted ``stop``) this long outside the named cylinder's
    zone ends as a failure: the frame no longer changes."""
    swap_control: bool = True
    """Run every ``choose`` start again under each other colour."""

    def eval_config(self, latency_s: tuple[float, ...]) -> EvalConfig:
        return EvalConfig(
            sim=self.suite.sim,
            executor=self.executor.covering(max(latency_s)),
            latency_s=latency_s,
            time_limit_s=self.time_limit_s,
            stall_s=self.stall_s,
        )


class PolicySpecError(ValueError):
    """A ``--policy`` that is neither a baseline nor a policy folder."""


def check_policy_spec(spec: str) -> str | None:
    """The baseline ``spec`` names, None for a folder; refuses anything else in one line."""
    if spec.startswith(BASELINE_PREFIX):
        name = spec.removeprefix(BASELINE_PREFIX)
        if name not in BASELINES:
            raise PolicySpecError(
                f"no baseline {name!r}; the baselines are "
                + ", ".join(BASELINE_PREFIX + b for b in BASELINES)
            )
        return name
    folder = Path(spec)
    if not (folder / "config.json").is_file() and not (folder / "model.gguf").is_file():
        raise PolicySpecError(
            f"{spec} is not a policy: expected a merged checkpoint folder (config.json) or a "
            f"GGUF export (model.gguf), or one of "
            + ", ".join(BASELINE_PREFIX + b for b in BASELINES)
        )
    return None


def default_backend(spec: str) -> str:
    """``gguf`` for a GGUF export, ``torch`` otherwise."""
    return "gguf" if (Path(spec) / "model.gguf").is_file() else "torch"


def policy_sha256(spec: str) -> str:
    """Content hash of a policy folder (:func:`~litevla.shipped.folder_sha256`), or of a
    baseline's name."""
    if check_policy_spec(spec) is not None:
        return hashlib.sha256(spec.encode()).hexdigest()
    return folder_sha256(Path(spec))


def nearest_in_view(sim: TurtleBotSim) -> int:
    """Index of the cylinder nearest the start among those in view (of all, where none is)."""
    arena = sim.arena
    seen = visible(arena, arena.start_pose, sim.config)
    if seen:
        return seen[0]
    x, y, _ = arena.start_pose
    return int(np.argmin(zone_gaps(arena, x, y, sim.config)))


def baseline_factory(name: str) -> PolicyFactory:
    if name == "stop":
        return lambda sim: ConstantPolicy("stop")
    if name == "nearest":
        return lambda sim: OraclePolicy(sim, target_index=nearest_in_view(sim))
    return OraclePolicy


@dataclass(frozen=True)
class Run:
    """One episode to run: who drives, under which colour's instruction."""

    driver: str
    """``policy`` or a baseline's name."""
    episode: Episode
    swapped_from: str | None = None
    """The episode's own colour when another one is named (the swap control)."""


_worker_factory: PolicyFactory | None = None
"""The policy under evaluation, built once per worker process."""


def _load_worker_policy(spec: str, backend: str, threads: int) -> None:
    global _worker_factory
    baseline = check_policy_spec(spec)
    if baseline is not None:
        _worker_factory = baseline_factory(baseline)
        return
    from litevla.runtime import PolicyConfig, load_policy

    policy = load_policy(PolicyConfig(backend=backend, checkpoint=Path(spec), threads=threads))  # type: ignore[arg-type]
    _worker_factory = lambda sim: policy  # noqa: E731


def _path_m(episode: EpisodeEval) -> float:
    poses = np.asarray(episode.trajectory)[:, :2]
    return float(np.hypot(*np.diff(poses, axis=0).T).sum())


def _run(run: Run, policy_config: EvalConfig, baseline_config: EvalConfig) -> dict[str, Any]:
    """One run's JSONL row."""
    if run.driver == "policy":
        assert _worker_factory is not None, "the worker's policy was not loaded"
        result = evaluate_episode(_worker_factory, run.episode.arena, policy_config)
    else:
        result = evaluate_episode(baseline_factory(run.driver), run.episode.arena, baseline_config)
    return episode_row(run, result, policy_config.sim)


def episode_row(run: Run, result: EpisodeEval, sim: SimConfig) -> dict[str, Any]:
    """The JSONL row of ``run`` that gave ``result`` (in this harness or through ROS 2)."""
    arena = run.episode.arena
    x, y, _ = arena.start_pose
    return {
        "driver": run.driver,
        "id": run.episode.id,
        "seed": run.episode.seed,
        "family": run.episode.family,
        "colour": run.episode.colour,
        "swapped_from": run.swapped_from,
        "room_seed": arena.seed,
        "start_pose": [round(v, 4) for v in arena.start_pose],
        "starts_in_success_zone": bool(zone_gaps(arena, x, y, sim).min() < 0),
        "success": result.success,
        "outcome": result.outcome,
        "collided": result.collided,
        "stopped_at": result.stopped_at,
        "time_to_target_s": result.time_to_target_s,
        "sim_time_s": result.sim_time_s,
        "path_m": round(_path_m(result), 4),
        "queries": result.queries,
        "parse_failures": result.parse_failures,
        "final_distance_m": round(result.final_distance_m, 4),
        "policy_wall_s": round(result.policy_wall_s, 4),
    }


def wilson_ci95(successes: int, n: int) -> tuple[float, float]:
    """The 95% Wilson score interval of a success rate of ``successes`` in ``n``."""
    if n == 0:
        return (0.0, 1.0)
    z = 1.959964
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (round(max(0.0, centre - half), 4), round(min(1.0, centre + half), 4))


def family_metrics(rows: list[dict[str, Any]], reference: dict[str, dict[str, Any]]) -> dict:
    """Success (count, rate, 95% interval), SPL, collisions, timeouts and the paired time ratio
    of ``rows`` (one driver's unswapped runs), against the operator's ``reference`` rows by id."""
    n = len(rows)
    successes = sum(r["success"] for r in rows)
    spl_terms = []
    mine, theirs = [], []
    for row in rows:
        ref = reference.get(row["id"])
        if ref is None or not ref["success"]:
            continue
        shortest = ref["path_m"]
        spl_terms.append(row["success"] * shortest / max(row["path_m"], shortest, 1e-9))
        if row["success"]:
            mine.append(row["time_to_target_s"])
            theirs.append(ref["time_to_target_s"])
    return {
        "episodes": n,
        "successes": successes,
        "success": round(successes / n, 4) if n else 0.0,
        "success_ci95": list(wilson_ci95(successes, n)),
        "spl": round(float(np.mean(spl_terms)), 4) if spl_terms else None,
        "spl_episodes": len(spl_terms),
        "collisions": sum(r["collided"] for r in rows),
        "collision_rate": round(sum(r["collided"] for r in rows) / n, 4) if n else 0.0,
        "timeouts": sum(r["outcome"] == "timeout" for r in rows),
        "stalled": sum(r["outcome"] == "stalled" for r in rows),
        "starts_in_success_zone": sum(r["starts_in_success_zone"] for r in rows),
        "time_ratio_to_operator": round(sum(mine) / sum(theirs), 4) if mine else None,
        "time_ratio_episodes": len(mine),
    }


def swap_metrics(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The instruction-swap control over ``choose`` runs of one driver (its own and swapped
    instructions): how often it stopped at the named cylinder, and at any cylinder."""
    n = len(rows)
    named = sum(r["success"] for r in rows)
    anywhere = sum(r["stopped_at"] is not None for r in rows)
    return {
        "runs": n,
        "reached_named": named,
        "reached_named_rate": round(named / n, 4) if n else 0.0,
        "reached_named_ci95": list(wilson_ci95(named, n)),
        "reached_any": anywhere,
        "consistency": round(named / anywhere, 4) if anywhere else None,
    }


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Every driver's metrics per family, overall and per named colour, from the runs' rows."""
    reference = {r["id"]: r for r in rows if r["driver"] == "operator" and not r["swapped_from"]}
    drivers: dict[str, Any] = {}
    for driver in dict.fromkeys(r["driver"] for r in rows):
        own = [r for r in rows if r["driver"] == driver]
        plain = [r for r in own if not r["swapped_from"]]
        families = {
            family: family_metrics([r for r in plain if r["family"] == family], reference)
            for family in FAMILIES
            if any(r["family"] == family for r in plain)
        }
        choose = [r for r in own if r["family"] == "choose"]
        if "choose" in families and any(r["swapped_from"] for r in choose):
            families["choose"]["swap"] = swap_metrics(choose)
        by_colour = {
            colour: family_metrics([r for r in plain if r["colour"] == colour], reference)
            for colour in COLOURS
            if any(r["colour"] == colour for r in plain)
        }
        drivers[driver] = {
            "families": families,
            "overall": family_metrics(plain, reference),
            "by_colour": by_colour,
        }
    return drivers


def success_text(m: dict[str, Any], counts: bool = True) -> str:
    """A family's success as tables print it: ``14% (14/100; 9%-22%)``, or ``14% (9%-22%)``
    without the counts."""
    low, high = m["success_ci95"]
    count = f"{m['successes']}/{m['episodes']}; " if counts else ""
    return f"{m['success']:.0%} ({count}{low:.0%}-{high:.0%})"


def markdown_table(results: dict[str, Any]) -> str:
    """One row per driver and family: success with count and interval, SPL, collisions,
    timeouts, time ratio and (``choose``) the swap control."""
    lines = [
        f"Suite v{results['suite_version']}, {results['episodes_label']}; policy "
        f"`{results['policy']}` ({results['backend']}, latency {results['latency_label']}, "
        f"{results['execution']}); host {results['host']}; commit {results['commit'][:12]}.",
        "",
        "| driver | family | success (n; 95% CI) | SPL | collisions | timeouts | "
        "time vs operator | swap: named / any |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for driver, metrics in results["drivers"].items():
        for family, m in [*metrics["families"].items(), ("overall", metrics["overall"])]:
            ratio = m["time_ratio_to_operator"]
            swap = m.get("swap")
            swap_text = (
                f"{swap['reached_named']}/{swap['runs']} / {swap['reached_any']}/{swap['runs']}"
                if swap
                else ""
            )
            lines.append(
                f"| {driver} | {family} | {success_text(m)} | "
                f"{'' if m['spl'] is None else format(m['spl'], '.2f')} | "
                f"{m['collisions']}/{m['episodes']} | {m['timeouts']} | "
                f"{'' if ratio is None else format(ratio, '.2f') + 'x'} "
                f"({m['time_ratio_episodes']}) | {swap_text} |"
            )
    return "\n".join(lines) + "\n"


def runs_for(episodes: Iterable[Episode], drivers: Iterable[str], swap_control: bool) -> list[Run]:
    """Every run of every driver: each episode, and for the policy on ``choose`` each other
    colour named (the baselines need no swap: two ignore the instruction, one is told it)."""
    runs = []
    for driver in drivers:
        for episode in episodes:
            runs.append(Run(driver, episode))
            if swap_control and episode.family == "choose" and driver == "policy":
                for colour in COLOURS:
                    if colour != episode.colour:
                        runs.append(Run(driver, episode.named(colour), episode.colour))
    return runs


def run_suite(
    spec: str,
    episodes: list[Episode],
    config: BenchmarkConfig,
    latency_s: tuple[float, ...] = (0.0,),
    backend: str | None = None,
    workers: int = 1,
    progress: bool = True,
    with_baselines: bool = True,
) -> list[dict[str, Any]]:
    """Every run's row: the policy ``spec`` (a folder or ``baseline:NAME``) and, unless told
    otherwise (rows kept from an earlier run of the same episodes), the baselines.

    ``workers`` processes each load the policy once; with several, each gets an equal share of
    the cores for inference.
    """
    baseline = check_policy_spec(spec)
    drivers = [*BASELINES] if with_baselines else []
    if baseline is None or latency_s != (0.0,) or not with_baselines:
        drivers.insert(0, "policy")  # else the policy is one of the baselines' rows
    runs = runs_for(episodes, drivers, config.swap_control)
    policy_config = config.eval_config(latency_s)
    baseline_config = config.eval_config((0.0,))
    threads = max(1, (os.cpu_count() or 1) // max(1, workers))
    loader = (spec, backend or default_backend(spec), threads)
    bar = tqdm(total=len(runs), unit="run", desc="benchmark", disable=not progress)
    rows: list[dict[str, Any]] = []
    if workers <= 1:
        _load_worker_policy(*loader)
        for run in runs:
            rows.append(_run(run, policy_config, baseline_config))
            bar.update()
    else:
        context = get_context("spawn")
        with ProcessPoolExecutor(workers, context, _load_worker_policy, loader) as pool:
            futures = [pool.submit(_run, run, policy_config, baseline_config) for run in runs]
            for future in futures:
                rows.append(future.result())
                bar.update()
    bar.close()
    return rows


def mean_query_s(rows: list[dict[str, Any]]) -> float:
    """Mean wall seconds per query of the policy's rows (its latency through ROS 2)."""
    own = [r for r in rows if r["driver"] == "policy"]
    queries = sum(r["queries"] for r in own)
    return sum(r["policy_wall_s"] for r in own) / queries if queries else 0.0


def run_cost(
    rows: list[dict[str, Any]], wall_s: float, workers: int, commit: str
) -> dict[str, Any]:
    """Wall time of a run of ``rows``, its throughput per driver, and the commit of the code
    that ran it (taken when the run started: the checkout may change while it runs)."""
    runs = {
        driver: sum(r["driver"] == driver for r in rows)
        for driver in dict.fromkeys(r["driver"] for r in rows)
    }
    return {
        "wall_s": round(wall_s, 1),
        "workers": workers,
        "host": host_id(),
        "runs": runs,
        "runs_per_minute": round(len(rows) / wall_s * 60, 1) if wall_s > 0 else None,
        "commit": commit,
    }


def latency_label(latency_s: tuple[float, ...], source: str | None) -> str:
    if len(latency_s) == 1:
        return f"{latency_s[0]:.3g} s ({source})" if source else f"{latency_s[0]:g} s"
    return f"{np.mean(latency_s):.3g} s mean of {len(latency_s)} measured ({source})"


def write_results(
    rows: list[dict[str, Any]],
    out: Path,
    *,
    spec: str,
    backend: str,
    episodes_label: str,
    split: str | None,
    config: BenchmarkConfig,
    latency_s: tuple[float, ...],
    latency_source: str | None = None,
    cost: dict[str, Any] | None = None,
    test_log: Path = TEST_LOG,
) -> dict[str, Any]:
    """Write ``out`` (results.json), its ``.md`` table and gzipped per-run rows beside it;
    on the ``test`` split, append the run to ``test_log``. ``cost``: what the run took
    (:func:`run_cost`). Returns the results."""
    drivers = summarize(rows)
    baseline = check_policy_spec(spec)
    own = "policy" if "policy" in drivers else baseline
    assert own is not None
    results = {
        "suite_version": SUITE_VERSION,
        "split": split,
        "episodes_label": episodes_label,
        "policy": spec,
        "policy_sha256": policy_sha256(spec),
        "backend": "baseline" if baseline else backend,
        "latency_s": list(latency_s),
        "latency_label": latency_label(latency_s, latency_source),
        "execution": config.executor.execution,
        "commit": cost["commit"] if cost else git_revision(),
        "host": host_id(),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "config": to_json(config),
        "cost": cost,
        "families": drivers[own]["families"],
        "overall": drivers[own]["overall"],
        "drivers": drivers,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + "\n")
    out.with_suffix(".md").write_text(markdown_table(results))
    with gzip.open(episodes_path(out), "wt") as file:
        file.writelines(json.dumps(row) + "\n" for row in rows)
    if split == "test":
        log_test_run(results, test_log)
    return results


def episodes_path(results: Path) -> Path:
    """Where the per-run rows of ``results`` (a results.json) are kept: gzipped JSONL beside it."""
    return results.with_suffix(".episodes.jsonl.gz")


def read_rows(results: Path) -> list[dict[str, Any]]:
    with gzip.open(episodes_path(results), "rt") as file:
        return [json.loads(line) for line in file]


def outcomes(rows: list[dict[str, Any]], driver: str) -> dict[str, bool]:
    """Whether each episode ``driver`` ran succeeded, by episode id; the swap runs left out."""
    return {r["id"]: r["success"] for r in rows if r["driver"] == driver and not r["swapped_from"]}


def log_test_run(results: dict[str, Any], test_log: Path = TEST_LOG) -> None:
    """Append one line (date, commit, policy sha256, settings) for a run on ``test``."""
    line = {
        key: results[key]
        for key in ("date", "commit", "policy", "policy_sha256", "backend", "latency_label")
    }
    line |= {"execution": results["execution"], "episodes": results["episodes_label"]}
    line |= {"host": results["host"], "suite_version": results["suite_version"]}
    test_log.parent.mkdir(parents=True, exist_ok=True)
    with test_log.open("a") as file:
        file.write(json.dumps(line) + "\n")
