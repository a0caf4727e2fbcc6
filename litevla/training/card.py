"""The model card beside a training run: what was trained, on what, and what it measured."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from litevla.actions import VERBS
from litevla.hardware import cpu_name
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
        ),
        f"- LoRA: r={lora['r']}, alpha={lora['alpha']}, dropout={lora['dropout']}, targets "
        f"{', '.join(lora['target_modules'])}, vision tower {vision}"
        f"; {metadata['trainable_parameters']:,} trainable parameters",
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
    evaluation = run / EVAL_DIR / "eval.json"
    baseline = run / EVAL_DIR / "operator" / "eval.json"
    if evaluation.exists() and baseline.exists():
        policy, operator = (json.loads(path.read_text()) for path in (evaluation, baseline))
        seeds = [episode["seed"] for episode in policy["episodes"]]
        lines += [
            f"## Closed loop in simulation (held-out arenas {seeds[0]}-{seeds[-1]})",
            "",
            f"- This policy: {policy['summary']}",
            f"- Scripted operator, same arenas: {operator['summary']}",
            f"- Plot: `{EVAL_DIR}/trajectories.png`",
            "",
        ]
    else:
        lines += [
            f"Closed-loop results appear here after `litevla eval sim --policy {run / 'merged'}`.",
            "",
        ]
    card = run / "MODEL_CARD.md"
    card.write_text("\n".join(lines))
    return card
