"""Agreement on the frames the robot sees in closed loop, beside the validation frames'.

A policy that agrees with fp32 on validation frames can still drive worse: each answer moves the
robot to the next frame, so the frames it meets are its own making, and one different answer
leads to frames no dataset holds. ``python -m experiments.table1.closed_loop`` (``make
reproduce-table1``) drives the shipped default policy under torch fp32 on the first
:data:`EPISODES_PER_FAMILY` episodes of each family of the benchmark's ``test`` split (logged
in its test log), keeps every frame it queried with its instruction, and scores each backend of
Table 1's stability section on :data:`FRAMES` of them, spread evenly over the run, with
``litevla bench latency``'s agreement pass. Writes ``results/closed_loop.json`` (committed) and
renders ``RESULTS.md`` again with it.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from experiments.table1.run import HERE, PACKAGES, RESULTS, bench_config, render
from litevla.hardware import environment, git_revision, host_id
from litevla.runs import RUNS

EPISODES_PER_FAMILY = 10
FRAMES = 400
CLOSED_LOOP = RESULTS.with_name("closed_loop.json")
FRAMES_FILE = RUNS / "table1" / "closed_loop_frames.npz"


class _Recorder:
    """A policy that keeps every frame it is asked about, with its instruction."""

    def __init__(self, policy: Any) -> None:
        self.policy, self.frames = policy, []

    def predict(self, image: np.ndarray, instruction: str) -> Any:
        self.frames.append((image.copy(), instruction))
        return self.policy.predict(image, instruction)


def drive(checkpoint: Path, execution: str) -> tuple[list[tuple[np.ndarray, str]], list[bool]]:
    """The frames ``checkpoint`` queried under torch fp32 with the executor ``execution``, and
    whether each episode succeeded."""
    from litevla.runtime import PolicyConfig, load_policy
    from litevla.sim.benchmark import BenchmarkConfig
    from litevla.sim.evaluate import evaluate_episode
    from litevla.sim.suite import FAMILIES, family_seeds, make_episode

    recorder = _Recorder(load_policy(PolicyConfig(checkpoint=checkpoint, threads=2)))
    config = BenchmarkConfig()
    config = replace(config, executor=replace(config.executor, execution=execution))
    eval_config = config.eval_config((0.0,))
    successes = []
    for family in FAMILIES:
        for seed in family_seeds("test", family, EPISODES_PER_FAMILY):
            arena = make_episode(family, seed).arena
            successes.append(evaluate_episode(lambda sim: recorder, arena, eval_config).success)
    return recorder.frames, successes


def run() -> dict[str, Any]:
    from litevla.policy_spec import default_execution
    from litevla.recipe import RECIPES, ensure_dataset
    from litevla.runtime.bench import measure, save_frames
    from litevla.shipped import folder_sha256
    from litevla.sim.benchmark import SUITE_VERSION, log_test_run

    section = yaml.safe_load((HERE / "config.yaml").read_text())["stability"]
    config = bench_config(section)
    ensure_dataset(RECIPES["default"].dataset)
    commit, started = git_revision(), time.perf_counter()
    execution = default_execution(config.checkpoint)
    frames, successes = drive(config.checkpoint, execution)
    spread = np.linspace(0, len(frames) - 1, min(FRAMES, len(frames)))
    picks = np.unique(spread.round().astype(int))
    save_frames(FRAMES_FILE, [frames[i] for i in picks])
    scoring = replace(config, dataset=None, frames_file=FRAMES_FILE, frames=len(picks))
    measured = measure(replace(scoring, warmup=0, repeats=1))
    results = {
        "policy": str(config.checkpoint),
        "policy_sha256": folder_sha256(config.checkpoint),
        "episodes_label": f"first {EPISODES_PER_FAMILY} per family of test",
        "execution": execution,
        "episodes": len(successes),
        "successes": sum(successes),
        "frames_seen": len(frames),
        "frames_scored": len(picks),
        "rows": [
            {key: row.get(key) for key in ("backend", "agreement", "raw_parse_failures")}
            for row in measured["rows"]
        ],
        "commit": commit,
        "minutes": round((time.perf_counter() - started) / 60, 1),
        "environment": environment(PACKAGES),
    }
    log_test_run(
        {
            **results,
            "date": time.strftime("%Y-%m-%dT%H:%M:%S+00:00", time.gmtime()),
            "backend": "torch",
            "latency_label": "0 s",
            "episodes_label": f"table1 closed-loop frames: {results['episodes_label']}",
            "host": host_id(),
            "suite_version": SUITE_VERSION,
        }
    )
    CLOSED_LOOP.write_text(json.dumps(results, indent=2) + "\n")
    return results


def main() -> None:
    results = run()
    rows = ", ".join(f"{r['backend']} {r['agreement']:.1%}" for r in results["rows"])
    print(f"agreement with fp32 on {results['frames_scored']} closed-loop frames: {rows}")
    print(f"wrote {render(json.loads(RESULTS.read_text()))}")


if __name__ == "__main__":
    main()
