"""The benchmark's reported figures: every configured policy on the ``test`` split.

``python -m experiments.benchmark.run`` runs the baselines once on the split's episodes, then
each policy in ``config.yaml`` (those whose folder exists; the others are listed as missing),
and keeps each result under ``results/`` (``<name>.json``, its table and its gzipped runs,
baselines included), then writes ``RESULTS.md`` from them. Every run on ``test`` is appended to
``test_log.jsonl``. ``--render-only`` rewrites ``RESULTS.md`` from the committed results, which
changes nothing.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import yaml

from experiments.claims import Claim, not_run
from litevla.hardware import git_revision
from litevla.policy_spec import default_execution
from litevla.sim.benchmark import (
    REPORTED_RESULTS,
    BenchmarkConfig,
    check_policy_spec,
    outcomes,
    read_rows,
    run_cost,
    run_suite,
    success_text,
    write_results,
)
from litevla.sim.suite import EPISODES_PER_FAMILY, FAMILIES, split_episodes

HERE = Path(__file__).resolve().parent
RESULTS_DIR = HERE.parent.parent / REPORTED_RESULTS
BASELINES = RESULTS_DIR / "baselines.json"
"""The baselines under the default executor; under another, ``baselines-<execution>.json``."""
ROS_RESULTS_DIR = RESULTS_DIR.with_name("results_ros")
"""Runs of ``litevla eval suite --ros`` (the nodes, real time) and their in-process twins, each
on a few ``test`` episodes per family with the baselines of the same episodes."""
PLAN_ENTRY = "plan"
"""The moving-while-reasoning claim's policy: config entries ``plan-<latency>s``."""
CLAIM_LATENCIES_S = (1.0, 2.5, 11.0)
"""The latencies the claim names (about 11 s: the paper's Pi 4), each judged on every check."""
MIN_SUCCESS = 0.8
MAX_TIME_RATIO = 1.5


def latency_checks(
    result: dict[str, Any], at_zero: dict[str, Any], operator: dict[str, Any]
) -> list[tuple[str, bool]]:
    """The moving-while-reasoning checks on one latency's result: it reaches the target, it
    collides no more than the operator nor than itself at 0 s, and it keeps moving, taking at
    most 1.5x the operator's time over the episodes both reached."""
    m, zero = result["drivers"]["policy"]["overall"], at_zero["drivers"]["policy"]["overall"]
    ratio = m["time_ratio_to_operator"]
    return [
        (
            f"success {success_text(m, counts=False)} >= {MIN_SUCCESS:.0%}",
            m["success"] >= MIN_SUCCESS,
        ),
        (
            f"collisions {m['collision_rate']:.1%} <= the operator's "
            f"{operator['collision_rate']:.1%}",
            m["collision_rate"] <= operator["collision_rate"],
        ),
        (
            f"collisions <= at 0 s ({zero['collision_rate']:.1%})",
            m["collision_rate"] <= zero["collision_rate"],
        ),
        (
            f"time {'-' if ratio is None else f'{ratio:.2f}'}x the operator's "
            f"<= {MAX_TIME_RATIO:g}x",
            ratio is not None and ratio <= MAX_TIME_RATIO,
        ),
    ]


def claims(results: dict[str, Any]) -> list[Claim]:
    """The moving-while-reasoning claim on ``test``: the plan policy's results at 0 s and at
    every latency the claim names, each judged on every check of :func:`latency_checks`."""
    name = "moving-while-reasoning"
    entries = {f"{PLAN_ENTRY}-{x:g}s": x for x in (0.0, *CLAIM_LATENCIES_S)}
    present = {key: results[key] for key in entries if key in results}
    missing = [f"{x:g} s" for key, x in entries.items() if key not in present]
    at_zero = present.pop(f"{PLAN_ENTRY}-0s", None)
    rows = [] if at_zero is None else [at_zero, *present.values()]
    operators = {r["execution"]: results.get(baselines_name(r["execution"])) for r in rows}
    if not rows or None in operators.values():
        return not_run((name,), "python -m experiments.benchmark.run --policies plan-0s ...")
    parts, holds = [], True
    for key, result in present.items():
        operator = operators[result["execution"]]["drivers"]["operator"]["overall"]
        checks = latency_checks(result, at_zero, operator)
        holds = holds and all(ok for _, ok in checks)
        parts.append(
            f"{entries[key]:g} s (`{result['execution']}`): "
            + ", ".join(f"{text} {'yes' if ok else 'NO'}" for text, ok in checks)
        )
    zero = at_zero["drivers"]["policy"]["overall"]
    text = (
        f"`{at_zero['policy']}`, test split: 0 s (`{at_zero['execution']}`) "
        f"{success_text(zero, counts=False)}; " + "; ".join(parts)
    )
    evidence = f"simulated, suite v{at_zero['suite_version']}, host {at_zero['host']}"
    if missing:
        text += f"; not run at {', '.join(missing)}"
        if holds:  # what ran holds, and what did not run may not
            return [Claim(name, text, None, evidence, "not run")]
    return [Claim(name, text, holds, evidence)]


def baselines_name(execution: str) -> str:
    """The stem of the results of the baselines driven under ``execution``: a row is judged
    beside the baselines of its own executor (``latency_aware`` queries on every frame, and
    so drives the operator otherwise than ``stop_and_wait``)."""
    default = BenchmarkConfig().executor.execution
    return BASELINES.stem if execution == default else f"{BASELINES.stem}-{execution}"


def split_baselines(results: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``results`` by stem, parted into the baselines (the default executor's first) and the
    policies' rows."""
    names = [BASELINES.stem, *(n for n in results if n.startswith(f"{BASELINES.stem}-"))]
    bases = {name: results[name] for name in names if name in results}
    return bases, {name: r for name, r in results.items() if name not in bases}


def _label(split: str) -> str:
    return f"{split} split, {EPISODES_PER_FAMILY} per family"


def run(config_file: Path, names: list[str] | None = None) -> None:
    """The configured entries on the split, each under its ``policy.json``'s executor (or the
    entry's ``execution``) and beside the baselines of the same episodes under it (driven first
    where not yet kept). An entry may set ``latency_s`` and ``swap_control: false`` (the latency
    rows: the swap control is the instruction's test, not the executor's)."""
    spec = yaml.safe_load(config_file.read_text())
    split, workers = spec["split"], spec["workers"]
    episodes = split_episodes(split)
    for name, entry in spec["policies"].items():
        if names and name not in names:
            continue
        try:
            check_policy_spec(entry["policy"])
        except ValueError as error:
            print(f"{name}: skipped, {error}")
            continue
        config = BenchmarkConfig(swap_control=entry.get("swap_control", True))
        execution = entry.get("execution") or default_execution(Path(entry["policy"]))
        config = replace(config, executor=replace(config.executor, execution=execution))
        common = {"episodes_label": _label(split), "split": split, "config": config}
        baselines = RESULTS_DIR / f"{baselines_name(execution)}.json"
        if not baselines.exists():
            _run_and_write(
                "baseline:operator", "baseline", (0.0,), episodes, workers, baselines, common, []
            )
        latency = tuple(entry.get("latency_s", [0.0]))
        _run_and_write(
            entry["policy"],
            entry["backend"],
            latency,
            episodes,
            workers,
            RESULTS_DIR / f"{name}.json",
            common,
            read_rows(baselines),
        )


def _run_and_write(
    policy: str,
    backend: str,
    latency: tuple[float, ...],
    episodes: list[Any],
    workers: int,
    out: Path,
    common: dict[str, Any],
    baseline_rows: list[dict[str, Any]],
) -> None:
    """Drive ``policy`` (with the baselines unless their ``baseline_rows`` are given) and write
    its result, with what the run cost, to ``out``."""
    started, commit = time.perf_counter(), git_revision()
    rows = run_suite(
        policy,
        episodes,
        common["config"],
        latency,
        None if backend == "baseline" else backend,
        workers,
        with_baselines=not baseline_rows,
    )
    cost = run_cost(rows, time.perf_counter() - started, workers, commit)
    write_results(
        [*rows, *baseline_rows],
        out,
        spec=policy,
        backend=backend,
        latency_s=latency,
        cost=cost,
        **common,
    )


def render(results_dir: Path = RESULTS_DIR, out: Path = HERE / "RESULTS.md") -> Path:
    """RESULTS.md from every committed ``results/*.json``: success per family with its 95%
    interval, the baselines first, then collisions, SPL and the swap control."""
    every = {p.stem: json.loads(p.read_text()) for p in sorted(results_dir.glob("*.json"))}
    bases, results = split_baselines(every)
    base = bases[BASELINES.stem]
    header = "| row | " + " | ".join(FAMILIES) + " | overall | collisions | SPL | choose swap |"
    lines = [
        "# Benchmark results (generated: `python -m experiments.benchmark.run --render-only`)",
        "",
        f"Suite v{base['suite_version']}, {base['episodes_label']}, host {base['host']}.",
        "Success rate with its 95% Wilson interval; every row ran the same episodes. The",
        "baselines answer at once; `choose swap` is the share of runs with each colour named",
        "that reached the named cylinder, and in brackets the share that stopped at any.",
        "",
        header,
        "| --- " * (len(FAMILIES) + 5) + "|",
    ]
    rows = [
        (f"baseline:{driver}" + ("" if name == BASELINES.stem else f", {r['execution']}"), m)
        for name, r in bases.items()
        for driver, m in r["drivers"].items()
    ]
    rows += [(name, r["drivers"]["policy"]) for name, r in results.items()]
    for label, metrics in rows:
        families, overall = metrics["families"], metrics["overall"]
        swap = families["choose"].get("swap")
        swap_text = (
            f"{swap['reached_named_rate']:.0%} ({swap['reached_any'] / swap['runs']:.0%})"
            if swap
            else ""
        )
        spl = "" if overall["spl"] is None else f"{overall['spl']:.2f}"
        lines.append(
            f"| {label} | "
            + " | ".join(success_text(families[f], counts=False) for f in FAMILIES)
            + f" | {success_text(overall, counts=False)} | {overall['collision_rate']:.1%} "
            + f"| {spl} | {swap_text} |"
        )
    lines += [
        "",
        "| row | policy | sha256 | backend | latency | executor | commit |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for label, source in [*bases.items(), *results.items()]:
        lines.append(
            f"| {label} | `{source['policy']}` | {source['policy_sha256'][:12]} | "
            f"{source['backend']} | {source['latency_label']} | {source['execution']} | "
            f"{source['commit'][:12]} |"
        )
    lines += backend_section(results_dir, results)
    lines += ros_section(results_dir.with_name(ROS_RESULTS_DIR.name))
    lines += [
        "",
        "What each run cost (wall time on the host named, `workers` processes):",
        "",
        "| row | runs | wall | runs per minute | workers | host |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for label, source in [*bases.items(), *results.items()]:
        cost = source["cost"]
        runs = sum(cost["runs"].values())
        lines.append(
            f"| {label} | {runs} | {cost['wall_s'] / 60:.1f} min | {cost['runs_per_minute']:.0f} "
            f"| {cost['workers']} | {cost['host']} |"
        )
    out.write_text("\n".join(lines) + "\n")
    return out


BESIDE_TORCH = {
    "default-gguf": "default-torch",
    "default-gguf-q8_0": "default-torch",
    "default-int8-openvino": "default-torch",
}
"""Rows that run one checkpoint (or its export) on another backend, and the torch fp32 row of
the same checkpoint they are compared with, episode by episode."""
MAX_BACKEND_GAP = 0.05
"""The project's bar for a deployed backend: its success at most this far from torch fp32's."""


def backend_section(results_dir: Path, results: dict[str, Any]) -> list[str]:
    """RESULTS.md's lines on each :data:`BESIDE_TORCH` row against its torch row: the success
    gap, and how many episodes ended as they did under torch."""
    pairs = [(row, torch) for row, torch in BESIDE_TORCH.items() if {row, torch} <= set(results)]
    if not pairs:
        return []
    lines = [
        "",
        "## Backends beside torch fp32",
        "",
        "The same checkpoint (or its export) on the same episodes: the gap in overall success,",
        "and the episodes that ended as they did under torch (success or not); the bar is a gap",
        f"of at most {MAX_BACKEND_GAP * 100:.0f} points.",
        "",
        "| row | beside | success | torch's | gap (points) | episodes ending as torch's | bar |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row, torch in pairs:
        ours, theirs = (
            outcomes(read_rows(results_dir / f"{name}.json"), "policy") for name in (row, torch)
        )
        same = sum(ours[e] == theirs[e] for e in theirs)
        gap = (sum(ours.values()) - sum(theirs.values())) / len(theirs)
        lines.append(
            f"| {row} | {torch} | {sum(ours.values())}/{len(ours)} | "
            f"{sum(theirs.values())}/{len(theirs)} | {gap * 100:+.1f} | {same}/{len(theirs)} | "
            f"{'met' if abs(gap) <= MAX_BACKEND_GAP else 'missed'} |"
        )
    return lines


def ros_section(ros_dir: Path) -> list[str]:
    """RESULTS.md's lines on the runs in ``ros_dir``: each policy and the baselines of its
    episodes, per family, with the query latency it drove at."""
    results = {p.stem: json.loads(p.read_text()) for p in sorted(ros_dir.glob("*.json"))}
    if not results:
        return []
    lines = [
        "",
        f"## Through the ROS 2 nodes (`{ros_dir.name}/`)",
        "",
        "`litevla eval suite --ros`: the sim bridge and `litevla-infer` as processes, in real",
        "time, judged by the same rule; `in-process` rows drove the same episodes in this",
        "harness at 0 s, to tell the nodes' cost from the backend's.",
        "",
        "| row | driver | " + " | ".join(FAMILIES) + " | overall | collisions | latency |",
        "| --- " * (len(FAMILIES) + 5) + "|",
    ]
    for name, result in results.items():
        for driver, m in result["drivers"].items():
            latency = result["latency_label"] if driver == "policy" else "0 s"
            lines.append(
                f"| {name} | {driver} | "
                + " | ".join(success_text(m["families"][f]) for f in FAMILIES)
                + f" | {success_text(m['overall'])} | {m['overall']['collisions']}/"
                + f"{m['overall']['episodes']} | {latency} |"
            )
    lines += [
        "",
        "| row | policy | sha256 | backend | split | executor | commit | host |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, r in results.items():
        lines.append(
            f"| {name} | `{r['policy']}` | {r['policy_sha256'][:12]} | {r['backend']} | "
            f"{r['episodes_label']} | {r['execution']} | {r['commit'][:12]} | {r['host']} |"
        )
    return lines


README = HERE.parent.parent / "README.md"
README_BEGIN = "<!-- results:begin (python -m experiments.benchmark.run --render-only) -->"
README_END = "<!-- results:end -->"
ROW_NAMES = {
    "default-torch": "default policy, torch fp32",
    "default-gguf": "its GGUF export",
    "default-gguf-q8_0": "its GGUF export, decoder at Q8_0",
    "default-int8-openvino": "it on `torch-int8-openvino`",
    "instruction-torch": "tiny policy on the families, torch fp32",
    "plan-0s": "plan policy (two actions within 3 s), torch fp32",
}


def readme_block(results_dir: Path = RESULTS_DIR) -> str:
    """The README's results table: success per family (95% interval) of every reported
    policy and baseline, the machine named by its one id."""
    every = {p.stem: json.loads(p.read_text()) for p in sorted(results_dir.glob("*.json"))}
    bases, results = split_baselines(every)
    base = bases[BASELINES.stem]
    order = [*(n for n in ROW_NAMES if n in results), *(n for n in results if n not in ROW_NAMES)]
    order = [name for name in order if results[name]["latency_s"] == [0.0]]  # at once only
    rows = [(ROW_NAMES.get(name, name), results[name]["drivers"]["policy"]) for name in order]
    rows += [(f"`baseline:{d}`", m) for d, m in base["drivers"].items()]
    lines = [
        "| `test`, 100 each | " + " | ".join(FAMILIES) + " | collisions |",
        "| --- " * (len(FAMILIES) + 2) + "|",
    ]
    for label, m in rows:
        cells = " | ".join(success_text(m["families"][f], counts=False) for f in FAMILIES)
        lines.append(f"| {label} | {cells} | {m['overall']['collision_rate']:.0%} |")
    sources = sorted({results[n]["latency_label"] + ", " + results[n]["execution"] for n in order})
    lines.append(
        f"\nSuite v{base['suite_version']}; policies answer at {'; '.join(sources)}; "
        f"host {base['host']}."
    )
    return "\n".join(lines)


def update_readme(readme: Path = README) -> None:
    text = readme.read_text()
    head, _, rest = text.partition(README_BEGIN)
    _, _, tail = rest.partition(README_END)
    readme.write_text(f"{head}{README_BEGIN}\n{readme_block()}\n{README_END}{tail}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=HERE / "config.yaml")
    parser.add_argument("--render-only", action="store_true")
    parser.add_argument("--policies", nargs="+", help="run only these entries of the config")
    args = parser.parse_args()
    if not args.render_only:
        run(args.config, args.policies)
    print(f"wrote {render()}")
    update_readme()
    print(f"updated {README}")


if __name__ == "__main__":
    main()
