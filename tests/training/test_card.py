"""The model card says what the base's weights are and gives each evaluated target its own
closed-loop section."""

import json

from litevla.model.smolvlm import CARD_FILE, SIM_LABEL
from litevla.training.card import EVAL_DIR, write_model_card


def _eval(summary: str, seeds: range) -> str:
    return json.dumps({"summary": summary, "episodes": [{"seed": seed} for seed in seeds]})


def test_card_names_the_base_weights_and_every_evaluated_colour(tmp_path):
    base = tmp_path / "base"
    base.mkdir()
    weights = {"label": SIM_LABEL, "language_model": "SmolLM2 as released", "vision_tower": "tiny"}
    (base / CARD_FILE).write_text(json.dumps(weights))
    run = tmp_path / "run"
    final = {
        "accuracy": 0.9,
        "verb_accuracy": 0.95,
        "parse_failure_rate": 0.0,
        "samples": 10,
        "per_class_accuracy": {"forward": 0.9},
        "confusion": {"forward": {"forward": 9, "stop": 1}},
    }
    config = {
        "base": "smollm2-sim",
        "lora": {"r": 8, "alpha": 8, "dropout": 0.1, "target_modules": ["q_proj"]}
        | {"vision_tower": "full", "train_added_tokens": True},
        "optim": {"epochs": 2.0, "batch_size": 8, "lr": 5e-4},
    }
    metadata = {
        "base": str(base),
        "config": config,
        "final": final,
        "dataset": "runs/data/sim_colours",
        "dataset_samples_sha256": "abc",
        "train_samples": 90,
        "val_samples": 10,
        "train_seconds": 60.0,
        "torch_threads": 1,
        "git_revision": "deadbeef",
        "total_parameters": 1,
        "trainable_parameters": 1,
    }
    run.mkdir()
    (run / "metadata.json").write_text(json.dumps(metadata))
    for colour in ("red", "blue"):
        folder = run / EVAL_DIR / colour
        (folder / "operator").mkdir(parents=True)
        (folder / "eval.json").write_text(_eval(f"policy on {colour}", range(3000, 3020)))
        (folder / "operator" / "eval.json").write_text(_eval("operator", range(3000, 3020)))
    card = write_model_card(run).read_text()
    assert f"({SIM_LABEL}: the language model is SmolLM2 as released; vision tower tiny)" in card
    assert "held-out arenas 3000-3019, target red)" in card
    assert "- This policy: policy on blue" in card
    assert card.index("target red") < card.index("target blue")
    assert "and the embedding and head rows of SmolVLM's added tokens;" in card
    assert "appear here after" not in card
