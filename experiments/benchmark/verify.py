"""``make verify``: the shipped checkpoints again, on a stated part of ``test``, against the
committed results.

For every committed result, the first :data:`EPISODES_PER_FAMILY` episodes of each family of
the ``test`` split (:data:`SLOW_EPISODES_PER_FAMILY` for the latency rows) are driven again by
the same driver (the shipped checkpoint with the result's ``policy_sha256``, or the baselines)
under the result's settings, without the swap control. A result holds when at least
:data:`MIN_AGREEMENT` of those episodes end as they did in the committed run (success or not)
and the success rate on them is within :data:`TOLERANCE`: the simulator is deterministic, and
what can differ between hosts is the policy's arithmetic (torch's and llama.cpp's kernels). One
line per result; exit 1 if any does not hold. The run looks at ``test``, so it is appended to
``test_log.jsonl``.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import replace
from typing import Any

from experiments.benchmark.run import RESULTS_DIR, split_baselines
from litevla.hardware import git_revision
from litevla.shipped import SHIPPED, read_manifest
from litevla.sim.benchmark import (
    BenchmarkConfig,
    log_test_run,
    outcomes,
    policy_sha256,
    read_rows,
    run_cost,
    run_suite,
)
from litevla.sim.suite import FAMILIES, family_seeds, make_episode

EPISODES_PER_FAMILY = 10
SLOW_EPISODES_PER_FAMILY = 3
"""For a row that answers late or runs under another executor than the default (the plan
policy's latency rows and the baselines beside them): so that ``make verify`` keeps within
20 min."""
MIN_AGREEMENT = 0.9
TOLERANCE = 0.10
WORKERS = 2


def check(name: str, result: dict[str, Any], spec: str, drivers: list[str]) -> list[bool]:
    """Drive ``spec`` again on the stated episodes; one line per driver; whether each held."""
    default = BenchmarkConfig().executor.execution
    slow = result["latency_s"] != [0.0] or result["execution"] != default
    count = SLOW_EPISODES_PER_FAMILY if slow else EPISODES_PER_FAMILY
    episodes = [
        make_episode(family, seed)
        for family in FAMILIES
        for seed in family_seeds("test", family, count)
    ]
    config = replace(BenchmarkConfig(), swap_control=False)
    config = replace(config, executor=replace(config.executor, execution=result["execution"]))
    latency = tuple(result["latency_s"])
    started, commit = time.perf_counter(), git_revision()
    rows = run_suite(spec, episodes, config, latency, result["backend"], WORKERS, progress=False)
    cost = run_cost(rows, time.perf_counter() - started, WORKERS, commit)
    committed = read_rows(RESULTS_DIR / f"{name}.json")
    held = []
    for driver in drivers:
        mine, theirs = outcomes(rows, driver), outcomes(committed, driver)
        same = sum(mine[i] == theirs[i] for i in mine)
        new, old = (sum(o[i] for i in mine) / len(mine) for o in (mine, theirs))
        holds = same / len(mine) >= MIN_AGREEMENT and abs(new - old) <= TOLERANCE
        held.append(holds)
        print(
            f"{name} {driver}: {same}/{len(mine)} episodes end as committed; success "
            f"{new:.0%} against {old:.0%} on them: {'holds' if holds else 'DOES NOT HOLD'}"
        )
    log_test_run(
        {
            **result,
            "policy": spec,
            "date": time.strftime("%Y-%m-%dT%H:%M:%S+00:00", time.gmtime()),
            "commit": cost["commit"],
            "episodes_label": f"make verify: first {count} per family of test",
            "host": cost["host"],
        }
    )
    return held


def main() -> None:
    manifest = read_manifest()
    by_sha = {entry["sha256"]: SHIPPED / name for name, entry in manifest.items()}
    held = []
    every = {p.stem: json.loads(p.read_text()) for p in sorted(RESULTS_DIR.glob("*.json"))}
    bases, results = split_baselines(every)
    for name, result in bases.items():
        held += check(name, result, "baseline:operator", ["stop", "nearest", "operator"])
    for name, result in results.items():
        folder = by_sha.get(result["policy_sha256"])
        if folder is None:
            print(f"{name}: no shipped checkpoint has its sha256: DOES NOT HOLD")
            held.append(False)
            continue
        assert policy_sha256(str(folder)) == result["policy_sha256"]
        held += check(name, result, str(folder), ["policy"])
    print(f"{sum(held)} of {len(held)} results hold")
    sys.exit(0 if all(held) else 1)


if __name__ == "__main__":
    main()
