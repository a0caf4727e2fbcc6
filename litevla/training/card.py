"""The model card beside a training run: what was trained, on what, and what it measured."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from litevla.actions import VERBS
from litevla.hardware import cpu_name
from litevla.model.smolvlm import CARD_FILE
from litevla.sim.world import TARGET_COLOURS
from litevla.training.config import TINY_BASE

EVAL_DIR = "eval_sim"
"""Sub-folder of a run where ``litevla eval sim`` writes the closed-loop results."""


def _confusion(confusion: dict[str, dict[str, int]]) -> list[str]:
    columns = list(next(iter(confusion.values())))
    lines = ["| true \\ predicted | " + " | ".join(columns) + " |"]
    lines.append("|" + " --- |" * (len(columns) + 1))
    lines += [
        f"| {verb} | " + " | ".join(str(row[c]) for c in columns) + " |"
        for verb, row in confusion.items()
        if sum(row.values())
    ]
    return lines


def _family(driver: dict[str, Any], family: str) -> dict[str, Any]:
    """One driver's metrics for ``family``, or over every family for ``overall``."""
    return driver["overall"] if family == "overall" else driver["families"][family]


def _benchmark_section(merged: Path) -> list[str]:
    """The benchmark's reported results measured on exactly these weights (by sha256)."""
    from litevla.sim.benchmark import REPORTED_RESULTS, policy_sha256
    from litevla.sim.suite import FAMILIES

    reported = [json.loads(p.read_text()) for p in sorted(REPORTED_RESULTS.glob("*.json"))]
    # a result names the run's folder or its shipped copy, whose bytes are the same
    sha = policy_sha256(str(merged)) if (merged / "config.json").is_file() else None
    mine = [r for r in reported if r["policy"] == str(merged) or r["policy_sha256"] == sha]
    if not mine:
        return []
    lines = [f"## Closed loop on the benchmark ({REPORTED_RESULTS.parent}/RESULTS.md)", ""]
    for result in mine:
        same = result["policy_sha256"] == sha
        lines.append(
            f"- {result['episodes_label']}, suite v{result['suite_version']}, "
            f"{result['backend']}, latency {result['latency_label']}, {result['execution']}, "
            f"host {result['host']}"
            + ("" if same else " (**measured on other weights**: retrained since)")
        )
        drivers = result["drivers"]
        for family in [*(f for f in FAMILIES if f in result["families"]), "overall"]:
            m = _family(drivers["policy"], family)
            low, high = m["success_ci95"]
            baselines = ", ".join(
                f"{name} {_family(drivers[name], family)['success']:.0%}"
                for name in ("stop", "nearest", "operator")
                if name in drivers
            )
            lines.append(
                f"  - {family}: success {m['successes']}/{m['episodes']} ({m['success']:.0%}, "
                f"95% CI {low:.0%}-{high:.0%}), collisions {m['collision_rate']:.0%}; "
                f"baselines on the same episodes: {baselines}"
            )
        colours = drivers["policy"].get("by_colour", {})
        lines.append(
            "  - by the colour named: "
            + ", ".join(f"{c} {m['successes']}/{m['episodes']}" for c, m in colours.items())
        )
    return [*lines, ""]


def write_model_card(run: Path) -> Path:
    """Render ``run/MODEL_CARD.md`` from ``metadata.json`` and, if present, the sim evaluation."""
    metadata: dict[str, Any] = json.loads((run / "metadata.json").read_text())
    config, final = metadata["config"], metadata["final"]
    lora = config["lora"]
    vision = {
        "lora": "adapted with LoRA too",
        "full": "and connector trained in full (the adapters are in the text model only)",
        "frozen": "frozen",
    }[lora["vision_tower"]]
    sha = metadata["dataset_samples_sha256"]
    substitute = config["base"] == TINY_BASE
    weights = Path(metadata["base"]) / CARD_FILE
    built = json.loads(weights.read_text()) if weights.exists() else None
    lines = [
        f"# Model card: {run.name}",
        "",
        f"- Base: `{metadata['base']}`"
        + (
            " (the project's tiny SmolVLM-architecture model, about "
            f"{metadata['total_parameters'] / 1e6:.1f} M parameters, pre-trained here on "
            "simulator captions because no pretrained SmolVLM can be downloaded offline; "
            "it stands in for SmolVLM-256M-Instruct and is not comparable to it)"
            if substitute
            else ""
        )
        + (
            f" ({built['label']}: the language model is {built['language_model']}; "
            f"vision tower {built['vision_tower']})"
            if built
            else ""
        ),
        f"- LoRA: r={lora['r']}, alpha={lora['alpha']}, dropout={lora['dropout']}, targets "
        f"{', '.join(lora['target_modules'])}, vision tower {vision}"
        + (
            ", and the embedding and head rows of SmolVLM's added tokens"
            if lora.get("train_added_tokens")
            else ""
        )
        + f"; {metadata['trainable_parameters']:,} trainable parameters",
        f"- Data: `{metadata['dataset']}` (samples sha256 `{sha}`), "
        f"{metadata['train_samples']} train / {metadata['val_samples']} validation frames, "
        "split by episode; horizontal flips mirror the action",
        f"- Training: {config['optim']['epochs']} epochs, batch {config['optim']['batch_size']}, "
        f"lr {config['optim']['lr']}, {metadata['train_seconds']} s on {cpu_name()} with "
        f"{metadata['torch_threads']} torch threads; git `{metadata['git_revision']}`",
        "- Outputs: `adapter/` (PEFT), `merged/` (merge_and_unload, loads with plain transformers)",
        "",
        "## Validation (held-out episodes)",
        "",
        f"- Exact-match action accuracy: **{final['accuracy']:.1%}** "
        f"(verb only: {final['verb_accuracy']:.1%}; outputs that do not parse: "
        f"{final['parse_failure_rate']:.1%}) on {final['samples']} frames, greedy and "
        "unconstrained",
        "- Per class: "
        + ", ".join(
            f"{verb} {final['per_class_accuracy'][verb]:.1%}"
            for verb in VERBS
            if verb in final["per_class_accuracy"]
        ),
        "",
        *_confusion(final["confusion"]),
        "",
    ]
    benchmark = _benchmark_section(run / "merged")
    lines += benchmark
    folders = [run / EVAL_DIR, *(run / EVAL_DIR / colour for colour in TARGET_COLOURS)]
    evaluated = [
        f for f in folders if (f / "eval.json").exists() and (f / "operator" / "eval.json").exists()
    ]
    for folder in evaluated if not benchmark else []:  # the benchmark replaces the old arenas
        policy, operator = (
            json.loads(path.read_text())
            for path in (folder / "eval.json", folder / "operator" / "eval.json")
        )
        seeds = [episode["seed"] for episode in policy["episodes"]]
        target = "" if folder.name == EVAL_DIR else f", target {folder.name}"
        lines += [
            f"## Closed loop in simulation (held-out arenas {seeds[0]}-{seeds[-1]}{target})",
            "",
            f"- This policy: {policy['summary']}",
            f"- Scripted operator, same arenas: {operator['summary']}",
            f"- Plot: `{folder.relative_to(run)}/trajectories.png`",
            "",
        ]
    if not evaluated and not benchmark:
        lines += [
            "Closed-loop results appear here once a committed benchmark result names this "
            f"policy's sha256 (`litevla eval suite --policy {run / 'merged'} --split dev`).",
            "",
        ]
    card = run / "MODEL_CARD.md"
    card.write_text("\n".join(lines))
    return card
