"""The ``litevla`` command: thin subcommands over the library functions.

A subcommand that runs a component's config takes ``--config FILE`` and ``--set key=value``
for its fields (:mod:`litevla.config`); its own flags are only what is not a config field
(inputs, outputs, seeds). Each subcommand imports its backend only when it runs, so
``litevla --help`` works on a robot that has neither MuJoCo nor torch.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

from litevla.config import ConfigError, add_config_arguments, load_config
from litevla.policy_spec import PolicyFileError
from litevla.runs import DEMO_OUT, EVAL_OUT
from litevla.runtime.config import BACKENDS
from litevla.shipped import ShippedCheckpointError


def _sim_record(args: argparse.Namespace) -> None:
    from litevla.sim.record import RecordConfig, record_dataset

    config = load_config(RecordConfig(), args.config, args.set)
    summary = record_dataset(args.out, episodes=args.episodes, seed=args.seed, config=config)
    print(
        f"recorded {summary.episodes} episodes, {summary.frames} frames, "
        f"{summary.commands} commands in {summary.seconds:.1f} s "
        f"({summary.frames_per_second:.1f} frames/s); operator reached the target in "
        f"{summary.successes}/{summary.episodes} episodes -> {args.out}"
    )


def _sim_recover(args: argparse.Namespace) -> None:
    from litevla.runtime import PolicyConfig, load_policy
    from litevla.sim.dagger import RecoveryConfig, record_round

    config = load_config(RecoveryConfig(), args.config, args.set)
    policy = load_policy(PolicyConfig(backend=args.backend, checkpoint=args.policy))
    drives, made = record_round(args.dataset, policy, config)
    print(f"{args.policy} in the training arenas: {drives.summary()}")
    print(
        f"recorded {made.episodes} recovery episodes, {made.frames} frames -> {args.dataset}; "
        f"prepare it again (litevla data prepare {args.dataset}) and train on it"
    )


def _sim_label_ceiling(args: argparse.Namespace) -> None:
    from litevla.sim.ceiling import label_ceiling

    ceiling = label_ceiling(args.dataset, args.neighbours)
    print(
        f"{args.dataset}: a {args.neighbours}-NN oracle on the true target bearing and distance "
        f"gets {ceiling:.1%} of the validation labels exactly right"
    )


def _sim_bench(args: argparse.Namespace) -> None:
    from litevla.sim.bench import main as bench_main

    bench_main(args.bench_args)


def _data_prepare(args: argparse.Namespace) -> None:
    from litevla.data.prepare import PrepareConfig, prepare_dataset

    config = load_config(PrepareConfig(), args.config, args.set)
    print(prepare_dataset(args.dataset, config, strict=args.strict).summary())


def _data_card(args: argparse.Namespace) -> None:
    from litevla.data.card import write_card

    print(f"wrote {write_card(args.dataset)}")


def _data_import_bag(args: argparse.Namespace) -> None:
    from litevla.data.bag import import_bag

    topics = {"image_topic": args.image_topic, "cmd_topic": args.cmd_topic}
    result = import_bag(
        args.bag, args.out, **topics, instruction=args.instruction, strict=args.strict
    )
    print(result.summary())


def _data_export_lerobot(args: argparse.Namespace) -> None:
    from litevla.data.lerobot import export_lerobot

    print(export_lerobot(args.dataset, args.out, video=args.video).summary())


def _data_import_lerobot(args: argparse.Namespace) -> None:
    from litevla.data.lerobot import import_lerobot

    print(import_lerobot(args.source, args.out, camera=args.camera).summary())


def _model_init_tiny(args: argparse.Namespace) -> None:
    from litevla.training.tiny_base import init_tiny

    print(
        f"wrote the tiny SmolVLM-architecture checkpoint (random weights) to {init_tiny(args.out)}"
    )


def _model_init_arch(args: argparse.Namespace) -> None:
    if args.text == "random":
        from litevla.model.build import init_smolvlm_256m

        out = init_smolvlm_256m(args.out)
        print(f"wrote the SmolVLM-256M architecture with RANDOM weights to {out}")
        return
    from litevla.model.smollm2 import WEIGHTS_NOTE
    from litevla.model.smolvlm import LABEL, init_smolvlm_256m_smollm2

    out = init_smolvlm_256m_smollm2(args.out)
    print(f"wrote SmolVLM-256M ({LABEL}: {WEIGHTS_NOTE}) to {out}")


def _train(args: argparse.Namespace) -> None:
    from litevla.recipe import RECIPES, build, train_policy
    from litevla.training.config import TrainConfig

    if args.recipe is not None:
        if args.config is not None or args.set:
            raise SystemExit("litevla train: --recipe takes no --config or --set")
        if args.recipe not in RECIPES:
            raise SystemExit(
                f"litevla train: no recipe {args.recipe!r}; the recipes are {', '.join(RECIPES)}"
            )
        out = build(RECIPES[args.recipe])
        final = json.loads((out / "metadata.json").read_text())["final"]
    else:
        config = load_config(TrainConfig(), args.config, args.set)
        final, out = train_policy(config)["final"], config.out
    print(
        f"exact-match accuracy {final['accuracy']:.1%}, verb accuracy "
        f"{final['verb_accuracy']:.1%}, parse failures {final['parse_failure_rate']:.1%} "
        f"on {final['samples']} validation frames -> {out}"
    )


def _eval_sim(args: argparse.Namespace) -> None:
    from litevla.control import ExecutorConfig
    from litevla.policy_spec import default_execution
    from litevla.runtime import PolicyConfig, load_policy
    from litevla.shipped import checkpoint_path
    from litevla.sim.evaluate import EvalConfig, compare_with_operator, measured_latency_s
    from litevla.training.card import EVAL_DIR, write_model_card

    args.policy = checkpoint_path(args.policy)  # a shipped checkpoint's short name works too
    run = args.policy.parent
    is_run = (run / "metadata.json").exists()
    out = args.out or (run / EVAL_DIR if is_run else EVAL_OUT)
    seeds = range(args.first_seed, args.first_seed + args.episodes)
    policy = load_policy(PolicyConfig(backend=args.backend, checkpoint=args.policy))
    recommended = ExecutorConfig(execution=default_execution(args.policy))
    config = load_config(EvalConfig(executor=recommended), args.config, args.set)
    sweep = [(latency,) for latency in args.latency_s]
    if args.latency_from:
        sweep.append(measured_latency_s(args.latency_from, args.latency_backend or args.backend))
    for latency in sweep or [config.latency_s]:
        name = f"latency_{latency[0]:g}s" if len(latency) == 1 else "latency_measured"
        executor = config.executor.covering(max(latency))
        compare_with_operator(
            policy,
            seeds,
            out / name if sweep else out,
            replace(config, executor=executor, latency_s=latency),
        )
    if is_run and not sweep:
        print(f"updated {write_model_card(run)}")


def _eval_sensitivity(args: argparse.Namespace) -> None:
    from litevla.runtime import PolicyConfig, load_policy
    from litevla.shipped import checkpoint_path
    from litevla.sim.sensitivity import SensitivityConfig, sensitivity

    config = load_config(SensitivityConfig(), args.config, args.set)
    if not (args.dataset / "samples.parquet").is_file():
        raise SystemExit(
            f"litevla eval sensitivity: {args.dataset} is not a prepared dataset (no "
            f"samples.parquet); run `litevla data prepare {args.dataset}` first"
        )
    checkpoint = checkpoint_path(args.policy)  # a shipped checkpoint's short name works too
    policy = load_policy(PolicyConfig(backend=args.backend, checkpoint=checkpoint))
    print(f"{checkpoint} on {args.dataset}'s validation frames:")
    print(sensitivity(policy, args.dataset, config).summary())


def _eval_suite(args: argparse.Namespace) -> None:
    import sys
    import time

    from litevla.control import EXECUTION_POLICIES
    from litevla.hardware import git_revision
    from litevla.policy_spec import default_execution
    from litevla.shipped import checkpoint_path, verify
    from litevla.sim.benchmark import (
        BenchmarkConfig,
        PolicySpecError,
        check_policy_spec,
        default_backend,
        episodes_path,
        mean_query_s,
        run_cost,
        run_suite,
        write_results,
    )
    from litevla.sim.evaluate import measured_latency_s
    from litevla.sim.suite import (
        EPISODES_PER_FAMILY,
        FAMILIES,
        make_episode,
        split_episodes,
        split_of,
    )

    def refuse(message: str) -> None:
        print(f"litevla eval suite: {message}", file=sys.stderr)
        raise SystemExit(2)

    if not args.policy.startswith("baseline:"):
        args.policy = str(checkpoint_path(args.policy))  # a shipped checkpoint's short name
    try:
        baseline = check_policy_spec(args.policy)
        verify(Path(args.policy))
    except (PolicySpecError, ShippedCheckpointError) as error:
        refuse(str(error))
    if args.family is not None and args.family not in FAMILIES:
        refuse(f"no family {args.family!r}; the families are {', '.join(FAMILIES)}")
    if (args.split is None) == (args.first_seed is None):
        refuse("give --split dev|test, or --family F --first-seed S --episodes N")
    families = tuple(FAMILIES) if args.family is None else (args.family,)
    count = args.episodes or EPISODES_PER_FAMILY
    if args.split is not None:
        if args.split not in ("dev", "test"):
            refuse(f"no split {args.split!r}; the splits are dev, test")
        episodes = split_episodes(args.split, families, count)
        split, label = args.split, f"{args.split} split, {count} per family"
    else:
        if args.family is None:
            refuse("--first-seed needs --family")
        seeds = range(args.first_seed, args.first_seed + count)
        episodes = [make_episode(args.family, seed) for seed in seeds]
        split = "test" if "test" in {split_of(seed) for seed in seeds} else None
        label = f"{args.family} seeds {seeds.start}-{seeds.stop - 1}"
    base = BenchmarkConfig()
    if baseline is None:  # the policy's recommended executor, unless told otherwise
        executor = replace(base.executor, execution=default_execution(Path(args.policy)))
        base = replace(base, executor=executor)
    config = load_config(base, args.config, args.set)
    if args.execution is not None and args.execution not in EXECUTION_POLICIES:
        refuse(f"no execution {args.execution!r}; it is one of {', '.join(EXECUTION_POLICIES)}")
    if args.execution:
        config = replace(config, executor=replace(config.executor, execution=args.execution))
    backend = args.backend or default_backend(args.policy)
    latency: tuple[float, ...] = (args.latency_s,)
    latency_source = str(args.latency_from) if args.latency_from else None
    if args.latency_from:
        latency = measured_latency_s(args.latency_from, backend)
    if args.ros:
        if baseline is not None:
            refuse("--ros drives a policy folder through the nodes; baselines run without it")
        if args.workers != 1 or args.latency_from or args.latency_s:
            refuse("--ros runs in real time, one episode at a time: no --workers, no latency")
        config = replace(config, swap_control=False)
    started, commit = time.perf_counter(), git_revision()
    if args.ros:
        from litevla.ros.loop import run_ros_suite

        rows = run_ros_suite(args.policy, episodes, config, backend, args.domain_id)
        latency, latency_source = (mean_query_s(rows),), "measured through ROS 2, real time"
    else:
        rows = run_suite(args.policy, episodes, config, latency, backend, args.workers)
    cost = run_cost(rows, time.perf_counter() - started, args.workers, commit)
    out = args.json or EVAL_OUT / "suite" / "results.json"
    write_results(
        rows,
        out,
        spec=args.policy,
        backend=backend,
        episodes_label=label,
        split=split,
        config=config,
        latency_s=latency,
        latency_source=latency_source,
        cost=cost,
    )
    print(out.with_suffix(".md").read_text())
    print(f"wrote {out}, {out.with_suffix('.md')} and {episodes_path(out)}")
    if split == "test":
        print("logged this test-split run in experiments/benchmark/test_log.jsonl")


def _quantize(args: argparse.Namespace) -> None:
    from litevla.runtime.quantize import quantize
    from litevla.shipped import checkpoint_path

    out = quantize(checkpoint_path(args.checkpoint), args.mode, args.out)
    print(f"wrote the {args.mode} NF4 checkpoint to {out}")


def _export_gguf(args: argparse.Namespace) -> None:
    from litevla.edge.export import ExportConfig, export_gguf
    from litevla.shipped import checkpoint_path

    config = load_config(ExportConfig(), args.config, args.set)
    out = export_gguf(checkpoint_path(args.checkpoint), args.out, config)
    print(f"wrote model.gguf and mmproj.gguf to {out}")


def _bench_latency(args: argparse.Namespace) -> None:
    from litevla.runtime.bench import main as bench_main

    bench_main(args.bench_args)


def _bench_ros(args: argparse.Namespace) -> None:
    from litevla.ros.bench import main as bench_main

    bench_main(args.bench_args)


def _bench_train(args: argparse.Namespace) -> None:
    from litevla.training.bench import main as bench_main

    bench_main(args.bench_args)


def _demo(args: argparse.Namespace) -> None:
    from litevla.demo import run_demo

    run_demo(args.out)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="litevla", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)

    def add(
        group: argparse._SubParsersAction,
        name: str,
        handler: Callable[[argparse.Namespace], None],
        help_text: str,
        own_options: bool = False,
    ) -> argparse.ArgumentParser:
        """``own_options``: the handler parses the rest of the line itself (benchmarks)."""
        sub = group.add_parser(
            name, help=help_text, description=help_text, add_help=not own_options
        )
        sub.set_defaults(passes_options=own_options)
        sub.set_defaults(handler=handler)
        return sub

    sim = commands.add_parser("sim", help="the simulated TurtleBot").add_subparsers(
        dest="sim_command", required=True
    )
    record = add(sim, "record", _sim_record, "record scripted-teleop episodes in simulation")
    record.add_argument("--episodes", type=int, default=40)
    record.add_argument("--seed", type=int, default=0, help="arena seed of the first episode")
    record.add_argument("--out", type=Path, required=True, help="dataset folder to write")
    add_config_arguments(record, "RecordConfig")
    recover = add(
        sim,
        "recover",
        _sim_recover,
        "a DAgger round: drive a policy in a dataset's training arenas, record the operator "
        "from states it visited",
    )
    recover.add_argument("dataset", type=Path, help="prepared simulated dataset to add them to")
    recover.add_argument("--policy", type=Path, required=True, help="merged checkpoint folder")
    recover.add_argument("--backend", default="torch", choices=BACKENDS)
    add_config_arguments(recover, "RecoveryConfig")
    ceiling = add(
        sim,
        "label-ceiling",
        _sim_label_ceiling,
        "exact-match of an oracle that knows the target's true bearing and distance",
    )
    ceiling.add_argument("dataset", type=Path, help="prepared simulated dataset")
    ceiling.add_argument("--neighbours", type=int, default=5)
    add(sim, "bench", _sim_bench, "print recording throughput (frames/s) on this machine", True)

    data = commands.add_parser("data", help="teleoperation datasets").add_subparsers(
        dest="data_command", required=True
    )
    prepare = add(data, "prepare", _data_prepare, "synchronise, preprocess and split a dataset")
    prepare.add_argument("dataset", type=Path)
    prepare.add_argument("--strict", action="store_true", help="fail on any bad input")
    add_config_arguments(prepare, "PrepareConfig")
    card = add(data, "card", _data_card, "write the data card (card.md, card.json)")
    card.add_argument("dataset", type=Path)
    bag = add(data, "import-bag", _data_import_bag, "import a rosbag2 (MCAP or sqlite3)")
    bag.add_argument("bag", type=Path)
    bag.add_argument("--out", type=Path, required=True)
    bag.add_argument("--image-topic", default=None, help="default: the only image topic")
    bag.add_argument("--cmd-topic", default=None, help="default: the only Twist topic")
    bag.add_argument("--instruction", default="", help="the task the operator followed")
    bag.add_argument("--strict", action="store_true", help="fail on any bad message")
    export_lerobot = add(
        data, "export-lerobot", _data_export_lerobot, "write a prepared dataset as LeRobot v3.0"
    )
    export_lerobot.add_argument("dataset", type=Path, help="prepared dataset folder")
    export_lerobot.add_argument("--out", type=Path, required=True, help="new folder to write")
    export_lerobot.add_argument("--video", action="store_true", help="camera as AV1 mp4")
    import_lerobot = add(
        data, "import-lerobot", _data_import_lerobot, "import a LeRobot v3.0 mobile-base dataset"
    )
    import_lerobot.add_argument("source", type=Path, help="LeRobotDataset v3.0 folder")
    import_lerobot.add_argument("--out", type=Path, required=True, help="dataset to add to")
    import_lerobot.add_argument("--camera", default=None, help="default: the only camera")

    model = commands.add_parser("model", help="SmolVLM checkpoints").add_subparsers(
        dest="model_command", required=True
    )
    tiny = add(model, "init-tiny", _model_init_tiny, "build the tiny offline SmolVLM checkpoint")
    tiny.add_argument("--out", type=Path, required=True)
    from litevla.model.smollm2 import NAME as SMOLLM2

    arch = add(model, "init-arch", _model_init_arch, "build a full-size architecture")
    arch.add_argument("arch", choices=["smolvlm-256m"])
    arch.add_argument(
        "--text",
        choices=["random", SMOLLM2],
        default="random",
        help="language model weights: random, or the released SmolLM2 (random vision tower)",
    )
    arch.add_argument("--out", type=Path, required=True)

    train = add(commands, "train", _train, "pre-train (tiny base) and LoRA-fine-tune a policy")
    add_config_arguments(train, "TrainConfig")
    train.add_argument(
        "--recipe",
        default=None,
        metavar="NAME",
        help="build a named recipe instead, each step unless current: default, plan, "
        "instruction or instruction-smollm2 (litevla.recipe.RECIPES)",
    )

    from litevla.runtime.quantize import QUANT_MODES

    quantize = add(commands, "quantize", _quantize, "save a bitsandbytes NF4 variant")
    quantize.add_argument(
        "checkpoint", type=Path, help="merged FP32 checkpoint folder or shipped name"
    )
    quantize.add_argument("--mode", choices=QUANT_MODES, default="hybrid")
    quantize.add_argument("--out", type=Path, required=True)
    export = add(commands, "export-gguf", _export_gguf, "export to GGUF for llama-cpp-python")
    export.add_argument(
        "checkpoint", type=Path, help="merged FP32 checkpoint folder or shipped name"
    )
    export.add_argument("--out", type=Path, required=True)
    add_config_arguments(export, "ExportConfig")

    evaluate = commands.add_parser("eval", help="evaluate policies").add_subparsers(
        dest="eval_command", required=True
    )
    sim_eval = add(evaluate, "sim", _eval_sim, "drive the simulated robot with a policy")
    sim_eval.add_argument(
        "--policy", type=Path, required=True, help="merged checkpoint (or GGUF export) folder"
    )
    sim_eval.add_argument("--backend", default="torch", choices=BACKENDS)
    sim_eval.add_argument("--first-seed", type=int, default=1000, help="held-out arenas from here")
    sim_eval.add_argument("--episodes", type=int, default=20)
    sim_eval.add_argument(
        "--out", type=Path, default=None, help="default: <run>/eval_sim beside the checkpoint"
    )
    sim_eval.add_argument(
        "--latency-s",
        type=float,
        action="append",
        default=[],
        help="sim seconds from frame to answer (repeatable: one run each, in <out>/latency_Xs)",
    )
    sim_eval.add_argument(
        "--latency-from",
        type=Path,
        help="draw each query's latency from a `litevla bench latency --json` file",
    )
    sim_eval.add_argument("--latency-backend", help="its row to draw from (default: --backend)")
    add_config_arguments(sim_eval, "EvalConfig")
    suite = add(
        evaluate,
        "suite",
        _eval_suite,
        "a policy on the benchmark's task suites, beside the trivial baselines",
    )
    suite.add_argument(
        "--policy",
        required=True,
        help="merged checkpoint folder, GGUF export folder, or baseline:stop|nearest|operator",
    )
    suite.add_argument("--split", default=None, help="dev (design, tuning) or test (reporting)")
    suite.add_argument("--family", default=None, help="reach, search, choose or obstacle")
    suite.add_argument("--first-seed", type=int, default=None, help="with --family: first seed")
    suite.add_argument("--episodes", type=int, default=None, help="per family (default 100)")
    suite.add_argument("--backend", default=None, choices=BACKENDS, help="default: from folder")
    latency = suite.add_mutually_exclusive_group()
    latency.add_argument("--latency-s", type=float, default=0.0, help="sim seconds per query")
    latency.add_argument(
        "--latency-from", type=Path, help="per-query seconds from `litevla bench latency --json`"
    )
    suite.add_argument(
        "--execution", default=None, help="stop_and_wait, replace_on_arrival or latency_aware"
    )
    suite.add_argument("--workers", type=int, default=1, help="processes running episodes")
    suite.add_argument(
        "--ros",
        action="store_true",
        help="drive the policy through the ROS 2 nodes (sim bridge + litevla-infer), real time",
    )
    suite.add_argument("--domain-id", type=int, default=61, help="with --ros: ROS_DOMAIN_ID")
    suite.add_argument("--json", type=Path, default=None, help="results.json to write")
    add_config_arguments(suite, "BenchmarkConfig")

    probe = add(
        evaluate,
        "sensitivity",
        _eval_sensitivity,
        "whether a policy's answer mirrors with the frame and changes with the named colour",
    )
    probe.add_argument("--policy", type=Path, required=True, help="checkpoint folder or name")
    probe.add_argument("--dataset", type=Path, required=True, help="prepared simulated dataset")
    probe.add_argument("--backend", default="torch", choices=BACKENDS)
    add_config_arguments(probe, "SensitivityConfig")

    bench = commands.add_parser("bench", help="benchmarks that print").add_subparsers(
        dest="bench_command", required=True
    )
    add(bench, "latency", _bench_latency, "print inference latency of every backend", True)
    add(bench, "ros", _bench_ros, "print ROS 2 loop latency, control rate and jitter", True)
    add(bench, "train", _bench_train, "print training throughput on this machine", True)

    demo = add(commands, "demo", _demo, "run the paper in miniature on the simulated robot")
    demo.add_argument("--out", type=Path, default=DEMO_OUT)
    return parser


def main(argv: Sequence[str] | None = None) -> None:
    """Run a subcommand; benchmarks take their own options (``litevla bench latency --help``)."""
    parser = build_parser()
    args, rest = parser.parse_known_args(argv)
    if rest and not args.passes_options:
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    args.bench_args = rest
    try:
        args.handler(args)
    except (ConfigError, PolicyFileError, ShippedCheckpointError) as error:
        parser.error(str(error))


if __name__ == "__main__":
    main()
