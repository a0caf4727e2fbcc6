"""The model card says what the base's weights are and gives each evaluated target its own
closed-loop section."""

import json

from litevla.model.smolvlm import CARD_FILE, SIM_LABEL
from litevla.training.card import EVAL_DIR, write_model_card


def _eval(summary: str, seeds: range) -> str:
    return json.dumps({"summary": summary, "episodes": [{"seed": seed} for seed in seeds]})


def make_run(tmp_path):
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
    return run


def test_card_names_the_base_weights_and_every_evaluated_colour(tmp_path):
    run = make_run(tmp_path)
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
    assert "appear here once" not in card


def test_the_benchmark_replaces_the_old_arenas_and_only_for_the_same_weights(tmp_path, monkeypatch):
    from litevla.sim.benchmark import REPORTED_RESULTS, policy_sha256

    monkeypatch.chdir(tmp_path)
    run = make_run(tmp_path)
    merged = run / "merged"
    merged.mkdir()
    (merged / "config.json").write_text("{}")
    (merged / "model.safetensors").write_bytes(b"weights")
    folder = run / EVAL_DIR
    (folder / "operator").mkdir(parents=True)
    (folder / "eval.json").write_text(_eval("policy", range(1000, 1020)))
    (folder / "operator" / "eval.json").write_text(_eval("operator", range(1000, 1020)))
    metrics = {"successes": 3, "episodes": 10, "success": 0.3, "success_ci95": [0.1, 0.6]}
    metrics |= {"collision_rate": 0.0}
    driver = {"families": {"reach": metrics}, "overall": metrics, "by_colour": {"red": metrics}}
    result = {
        "policy": str(merged),
        "policy_sha256": policy_sha256(str(merged)),
        "episodes_label": "test split, 10 per family",
        "suite_version": "1",
        "backend": "torch",
        "latency_label": "0 s",
        "execution": "stop_and_wait",
        "host": "a host",
        "families": {"reach": metrics},
        "overall": metrics,
        "drivers": {"policy": driver, "operator": driver},
    }
    REPORTED_RESULTS.mkdir(parents=True)
    (REPORTED_RESULTS / "mine.json").write_text(json.dumps(result))
    card = write_model_card(run).read_text()
    assert "  - reach: success 3/10 (30%, 95% CI 10%-60%)" in card
    assert "baselines on the same episodes: operator 30%" in card
    assert "held-out arenas 1000-1019" not in card and "other weights" not in card
    assert "appear here once" not in card, "no call for results beside the benchmark's"
    (merged / "model.safetensors").write_bytes(b"retrained")
    assert "**measured on other weights**" in write_model_card(run).read_text()
    (merged / "model.safetensors").write_bytes(b"weights")
    shipped_copy = result | {"policy": "experiments/checkpoints/mine"}  # the same bytes, shipped
    (REPORTED_RESULTS / "mine.json").write_text(json.dumps(shipped_copy))
    assert "  - reach: success 3/10" in write_model_card(run).read_text()
    (REPORTED_RESULTS / "mine.json").write_text(json.dumps(shipped_copy | {"policy_sha256": "x"}))
    assert "Closed loop on the benchmark" not in write_model_card(run).read_text()
