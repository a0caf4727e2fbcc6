"""The ``litevla`` command: thin subcommands over the library functions.

Each subcommand imports its backend only when it runs, so ``litevla --help`` works on a robot
that has neither MuJoCo nor torch.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from litevla.config import override
from litevla.runtime.config import BACKENDS

SET_OPTION: dict[str, Any] = {
    "action": "append",
    "default": [],
    "metavar": "KEY=VALUE",
    "help": "override a config field (repeatable; dots for nested fields)",
}


def _sim_record(args: argparse.Namespace) -> None:
    from litevla.sim.record import RecordConfig, record_dataset

    config = override(RecordConfig(), args.set)
    summary = record_dataset(args.out, episodes=args.episodes, seed=args.seed, config=config)
    print(
        f"recorded {summary.episodes} episodes, {summary.frames} frames, "
        f"{summary.commands} commands in {summary.seconds:.1f} s "
        f"({summary.frames_per_second:.1f} frames/s); operator reached the target in "
        f"{summary.successes}/{summary.episodes} episodes -> {args.out}"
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

    config = override(PrepareConfig(), args.set)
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
    from litevla.model.build import init_tiny

    print(
        f"wrote the tiny SmolVLM-architecture checkpoint (random weights) to {init_tiny(args.out)}"
    )


def _model_init_arch(args: argparse.Namespace) -> None:
    from litevla.model.build import init_smolvlm_256m

    out = init_smolvlm_256m(args.out)
    print(f"wrote the SmolVLM-256M architecture with RANDOM weights to {out}")


def _train(args: argparse.Namespace) -> None:
    from litevla.config import load_config
    from litevla.training.config import TrainConfig
    from litevla.training.train import train

    config = load_config(TrainConfig(), args.config, args.set)
    final = train(config)["final"]
    print(
        f"exact-match accuracy {final['accuracy']:.1%}, verb accuracy "
        f"{final['verb_accuracy']:.1%}, parse failures {final['parse_failure_rate']:.1%} "
        f"on {final['samples']} validation frames -> {config.out}"
    )


def _eval_sim(args: argparse.Namespace) -> None:
    from litevla.runtime import PolicyConfig, load_policy
    from litevla.sim.evaluate import EvalConfig, compare_with_operator, measured_latency_s
    from litevla.training.card import EVAL_DIR, write_model_card

    run = args.policy.parent
    is_run = (run / "metadata.json").exists()
    out = args.out or (run / EVAL_DIR if is_run else Path("runs/eval"))
    seeds = range(args.first_seed, args.first_seed + args.episodes)
    policy = load_policy(PolicyConfig(backend=args.backend, checkpoint=args.policy))
    config = override(EvalConfig(), args.set)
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


def _quantize(args: argparse.Namespace) -> None:
    from litevla.runtime.quantize import quantize

    out = quantize(args.checkpoint, args.mode, args.out)
    print(f"wrote the {args.mode} NF4 checkpoint to {out}")


def _export_gguf(args: argparse.Namespace) -> None:
    from litevla.edge.export import ExportConfig, export_gguf

    config = ExportConfig(quant=args.quant, hybrid=not args.full, mmproj_type=args.mmproj_type)
    print(f"wrote model.gguf and mmproj.gguf to {export_gguf(args.checkpoint, args.out, config)}")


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
    record.add_argument("--set", **SET_OPTION)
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
    prepare.add_argument("--set", **SET_OPTION)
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
    arch = add(model, "init-arch", _model_init_arch, "build a full-size architecture (random)")
    arch.add_argument("arch", choices=["smolvlm-256m"])
    arch.add_argument("--out", type=Path, required=True)

    train = add(commands, "train", _train, "pre-train (tiny base) and LoRA-fine-tune a policy")
    train.add_argument("--config", type=Path, default=None, help="YAML, e.g. configs/train/*")
    train.add_argument("--set", **SET_OPTION)

    from litevla.edge.export import QUANT_TYPES
    from litevla.runtime.quantize import QUANT_MODES

    quantize = add(commands, "quantize", _quantize, "save a bitsandbytes NF4 variant")
    quantize.add_argument("checkpoint", type=Path, help="merged FP32 checkpoint folder")
    quantize.add_argument("--mode", choices=QUANT_MODES, default="hybrid")
    quantize.add_argument("--out", type=Path, required=True)
    export = add(commands, "export-gguf", _export_gguf, "export to GGUF for llama-cpp-python")
    export.add_argument("checkpoint", type=Path, help="merged FP32 checkpoint folder")
    export.add_argument("--quant", choices=list(QUANT_TYPES), default="Q4_0")
    export.add_argument("--full", action="store_true", help="quantize the output tensor too")
    export.add_argument("--mmproj-type", choices=["f16", "f32"], default="f16")
    export.add_argument("--out", type=Path, required=True)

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
    sim_eval.add_argument("--set", **SET_OPTION)

    bench = commands.add_parser("bench", help="benchmarks that print").add_subparsers(
        dest="bench_command", required=True
    )
    add(bench, "latency", _bench_latency, "print inference latency of every backend", True)
    add(bench, "ros", _bench_ros, "print ROS 2 loop latency, control rate and jitter", True)
    add(bench, "train", _bench_train, "print training throughput on this machine", True)

    demo = add(commands, "demo", _demo, "run the paper in miniature on the simulated robot")
    demo.add_argument("--out", type=Path, default=Path("runs/demo"))
    return parser


def main(argv: Sequence[str] | None = None) -> None:
    """Run a subcommand; benchmarks take their own options (``litevla bench latency --help``)."""
    parser = build_parser()
    args, rest = parser.parse_known_args(argv)
    if rest and not args.passes_options:
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    args.bench_args = rest
    args.handler(args)


if __name__ == "__main__":
    main()
