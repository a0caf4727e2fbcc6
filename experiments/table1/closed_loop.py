"""Agreement on the frames the robot sees in closed loop, beside the validation frames'.

A policy that agrees with fp32 on validation frames can still drive worse: each answer moves the
robot to the next frame, so the frames it meets are its own making, and one different answer
leads to frames no dataset holds. ``python -m experiments.table1.closed_loop`` (``make
reproduce-table1``) drives each policy of :data:`DRIVES` under torch fp32 on the first episodes
of each family of the benchmark's ``test`` split (logged in its test log), keeps every frame it
queried with its instruction, and scores each backend of Table 1's stability section, and the
GGUF export with its head quantized too (``gguf-full``), on frames spread evenly over the run,
with ``litevla bench latency``'s agreement pass. Writes ``results/closed_loop.json``
(committed) and renders ``RESULTS.md`` again with it; ``--policies`` drives only the named
ones and keeps the others' committed entries.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from experiments.table1.run import HERE, PACKAGES, RESULTS, bench_config, render
from litevla.hardware import environment, git_revision, host_id
from litevla.runs import RUNS

CLOSED_LOOP = RESULTS.with_name("closed_loop.json")


@dataclass(frozen=True)
class Drive:
    """A shipped policy driven in closed loop, and how many of its frames are scored."""

    checkpoint: str
    """A shipped checkpoint's short name (:mod:`litevla.shipped`)."""
    episodes_per_family: int
    """The first this many ``test`` episodes of each family."""
    frames: int
    """Frames scored, spread evenly over those the policy queried."""
    what: str
    """The policy in words, for ``RESULTS.md``."""


DRIVES = {
    "default": Drive("default", 10, 400, "the shipped default policy (tiny)"),
    "smollm2": Drive(
        "smollm2",
        5,
        200,
        "the shipped SmolLM2 policy (SmolLM2-135M-Instruct's released weights)",
    ),
}
"""The policies whose closed-loop frames are scored: the SmolLM2 policy on fewer episodes and
frames, since each of its queries costs many of the tiny policy's."""


class _Recorder:
    """A policy that keeps every frame it is asked about, with its instruction."""

    def __init__(self, policy: Any) -> None:
        self.policy, self.frames = policy, []

    def predict(self, image: np.ndarray, instruction: str) -> Any:
        self.frames.append((image.copy(), instruction))
        return self.policy.predict(image, instruction)


def drive(
    checkpoint: Path, execution: str, episodes_per_family: int, split: str = "test"
) -> tuple[list[tuple[np.ndarray, str]], list[bool]]:
    """The frames ``checkpoint`` queried under torch fp32 with the executor ``execution`` on the
    first ``episodes_per_family`` episodes of each family of ``split``, and whether each
    episode succeeded."""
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
        for seed in family_seeds(split, family, episodes_per_family):
            arena = make_episode(family, seed).arena
            successes.append(evaluate_episode(lambda sim: recorder, arena, eval_config).success)
    return recorder.frames, successes


def drive_and_keep(
    frames_name: str, checkpoint_name: str, episodes_per_family: int, frames: int, split: str
) -> tuple[Any, dict[str, Any]]:
    """Drive the shipped checkpoint ``checkpoint_name`` under torch fp32 on ``split``
    (:func:`drive`) and keep ``frames`` of the frames it queried, spread evenly, in
    ``runs/table1/<frames_name>.npz``. Returns the bench config that scores them (the stability
    section's settings, one pass each) and what was driven, as fields of a result."""
    from litevla.policy_spec import default_execution
    from litevla.runtime.bench import save_frames
    from litevla.shipped import SHIPPED, checkpoint_path, folder_sha256

    section = yaml.safe_load((HERE / "config.yaml").read_text())["stability"]
    checkpoint = checkpoint_path(checkpoint_name)
    execution = default_execution(checkpoint)
    seen, successes = drive(checkpoint, execution, episodes_per_family, split)
    spread = np.linspace(0, len(seen) - 1, min(frames, len(seen)))
    picks = np.unique(spread.round().astype(int))
    frames_file = save_frames(RUNS / "table1" / f"{frames_name}.npz", [seen[i] for i in picks])
    scoring = replace(
        bench_config(section),
        checkpoint=checkpoint,
        dataset=None,
        frames_file=frames_file,
        frames=len(picks),
        warmup=0,
        repeats=1,
    )
    driven = {
        "policy": str(SHIPPED / checkpoint_name),
        "policy_sha256": folder_sha256(SHIPPED / checkpoint_name),
        "episodes_label": f"first {episodes_per_family} per family of {split}",
        "execution": execution,
        "episodes": len(successes),
        "successes": sum(successes),
        "frames_seen": len(seen),
        "frames_scored": len(picks),
    }
    return scoring, driven


def run_drive(name: str, spec: Drive) -> dict[str, Any]:
    """Drive ``spec``'s policy, score its frames under every backend, log the run on test."""
    from litevla.runtime.bench import measure
    from litevla.sim.benchmark import SUITE_VERSION, log_test_run

    commit, started = git_revision(), time.perf_counter()
    scoring, driven = drive_and_keep(
        f"closed_loop_frames_{name}", spec.checkpoint, spec.episodes_per_family, spec.frames, "test"
    )
    rows = measure(scoring)["rows"]
    full = measure(replace(scoring, backends=("torch", "gguf"), gguf_hybrid=False))["rows"]
    rows += [{**row, "backend": "gguf-full"} for row in full if row["backend"] == "gguf"]
    results = {
        **driven,
        "what": spec.what,
        "rows": [
            {key: row.get(key) for key in ("backend", "agreement", "raw_parse_failures")}
            for row in rows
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
            "episodes_label": f"table1 closed-loop frames: {driven['episodes_label']}",
            "host": host_id(),
            "suite_version": SUITE_VERSION,
        }
    )
    return results


def run(names: list[str]) -> dict[str, Any]:
    """Drive the policies ``names``; the others keep their committed entries."""
    committed = json.loads(CLOSED_LOOP.read_text()) if CLOSED_LOOP.exists() else {}
    policies = dict(committed.get("policies", {}))
    for name in names:
        policies[name] = run_drive(name, DRIVES[name])
    results = {"policies": {name: policies[name] for name in DRIVES if name in policies}}
    CLOSED_LOOP.write_text(json.dumps(results, indent=2) + "\n")
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policies", nargs="+", choices=list(DRIVES), default=list(DRIVES))
    args = parser.parse_args()
    for name, result in run(args.policies)["policies"].items():
        rows = ", ".join(f"{r['backend']} {r['agreement']:.1%}" for r in result["rows"])
        print(f"{name}: agreement with fp32 on {result['frames_scored']} frames: {rows}")
    print(f"wrote {render(json.loads(RESULTS.read_text()))}")


if __name__ == "__main__":
    main()
