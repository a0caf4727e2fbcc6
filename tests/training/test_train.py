"""LoRA fine-tuning end to end on a small dataset: learns, checkpoints, merges and resumes."""

import json

import pytest
import torch
from transformers import AutoProcessor, Idefics3ForConditionalGeneration

from litevla.policy_spec import read_policy_spec
from litevla.training.config import LoraConfig, OptimConfig, TrainConfig
from litevla.training.data import action_samples, collate
from litevla.training.train import (
    add_lora,
    answer_token_hits,
    fit,
    score,
    train,
)


def _trainable(tiny_base, lora: LoraConfig) -> list[str]:
    model = add_lora(Idefics3ForConditionalGeneration.from_pretrained(tiny_base), lora)
    return [n for n, p in model.named_parameters() if p.requires_grad]


def test_lora_adapts_only_the_configured_projections(tiny_base):
    names = _trainable(tiny_base, LoraConfig(vision_tower="lora"))
    assert names and all("lora_" in n for n in names)
    assert any("vision_model" in n and "q_proj" in n for n in names)
    assert any("text_model" in n and "gate_proj" in n for n in names)
    assert not any("up_proj" in n or "lm_head" in n or "connector" in n for n in names)
    names = _trainable(tiny_base, LoraConfig(vision_tower="frozen"))
    assert names and all("lora_" in n for n in names)
    assert not any("vision_model" in n for n in names)


def test_full_vision_side_trains_tower_and_connector_with_text_adapters(tiny_base):
    names = _trainable(tiny_base, LoraConfig())
    vision = [n for n in names if "vision_model" in n or "connector" in n]
    assert any("patch_embedding" in n for n in vision) and any("mlp.fc1" in n for n in vision)
    assert any("connector" in n and "modality_projection" in n for n in vision)
    assert not any("lora_" in n for n in vision)
    text = [n for n in names if n not in vision]
    assert text and all("lora_" in n and "text_model" in n for n in text)
    assert not any("lm_head" in n or "embed_tokens" in n for n in names)


def test_a_fit_stopped_mid_epoch_goes_on_to_the_weights_of_one_never_stopped(
    tiny_base, tmp_path, monkeypatch
):
    """Saved every step and stopped in its second epoch, a fit resumes from the state file
    (batch order, flips, dropout, optimizer) and ends with an uninterrupted fit's weights."""
    import numpy as np
    from PIL import Image

    from litevla.model.prompt import DEFAULT_INSTRUCTION, action_question
    from litevla.training import train as train_module
    from litevla.training.data import Sample

    rng = np.random.default_rng(0)
    samples = []
    for index, answer in enumerate(["stop", "forward_0.2_1.0s", "turn_left_0.5_1.0s"] * 2):
        path = tmp_path / f"{index}.png"
        Image.fromarray(rng.integers(0, 256, (224, 224, 3), dtype=np.uint8)).save(path)
        samples.append(Sample(path, action_question(DEFAULT_INSTRUCTION), answer, True))
    processor = AutoProcessor.from_pretrained(tiny_base)
    optim = OptimConfig(epochs=2, batch_size=2, lr=1e-3, warmup_steps=1)

    def fitted(state_path):
        torch.manual_seed(0)
        model = add_lora(Idefics3ForConditionalGeneration.from_pretrained(tiny_base), LoraConfig())
        kwargs = dict(seed=0, flip_prob=0.5, desc="fit", evaluate=lambda epoch: {})
        fit(model, processor, samples, optim, state_path=state_path, save_every_s=0, **kwargs)
        return {n: p.detach() for n, p in model.named_parameters() if p.requires_grad}

    whole = fitted(tmp_path / "whole.pt")
    calls = []

    def collate_then_stop(*args):
        calls.append(1)
        if len(calls) == 5:  # the second batch of the second epoch
            raise KeyboardInterrupt
        return collate(*args)

    monkeypatch.setattr(train_module, "collate", collate_then_stop)
    with pytest.raises(KeyboardInterrupt):
        fitted(tmp_path / "stopped.pt")
    monkeypatch.setattr(train_module, "collate", collate)
    resumed = fitted(tmp_path / "stopped.pt")
    for name, value in whole.items():
        assert torch.equal(resumed[name], value), name


def test_vision_tower_mode_is_checked():
    with pytest.raises(ValueError, match="vision_tower"):
        LoraConfig(vision_tower="half")


def test_fit_learns_a_few_samples(sim_dataset, tiny_base):
    torch.manual_seed(0)
    model = Idefics3ForConditionalGeneration.from_pretrained(tiny_base)
    processor = AutoProcessor.from_pretrained(tiny_base)
    train_samples = action_samples(sim_dataset, "train")
    samples = train_samples[:: len(train_samples) // 8][:8]  # distinct scenes, not neighbours
    batch = collate(processor, samples)
    model.eval()
    loss_before = model(**batch).loss.item()
    assert not answer_token_hits(model, batch).any()
    fit(
        model,
        processor,
        samples,
        OptimConfig(epochs=60, batch_size=8, lr=2e-3, warmup_steps=5),
        seed=0,
        flip_prob=0.0,
        desc="overfit",
        evaluate=lambda epoch: {},
    )
    model.eval()
    assert model(**batch).loss.item() < loss_before / 4
    assert answer_token_hits(model, batch).any(), "some labels are reproduced exactly"


def test_train_writes_adapter_merged_model_and_metadata_then_resumes(
    sim_dataset, tiny_base, tmp_path, capsys
):
    config = TrainConfig(
        base=str(tiny_base),
        dataset=sim_dataset,
        out=tmp_path / "run",
        optim=OptimConfig(epochs=1, batch_size=16, warmup_steps=2),
        eval_max_samples=16,
        frame_position="after_question",
    )
    metadata = train(config)
    assert (config.out / "adapter" / "adapter_config.json").exists()
    merged = Idefics3ForConditionalGeneration.from_pretrained(config.out / "merged")
    assert not any("lora" in name for name, _ in merged.named_parameters())
    base_weights = Idefics3ForConditionalGeneration.from_pretrained(tiny_base).state_dict()
    tower = next(name for name in base_weights if name.endswith("patch_embedding.weight"))
    assert not torch.equal(merged.state_dict()[tower], base_weights[tower]), (
        "the merged model carries the trained vision tower, not the base's"
    )
    AutoProcessor.from_pretrained(config.out / "merged")
    saved = json.loads((config.out / "metadata.json").read_text())
    assert saved["config"]["lora"]["r"] == 8
    assert (
        saved["dataset_samples_sha256"]
        == json.loads((sim_dataset / "manifest.json").read_text())["samples_sha256"]
    )
    assert saved["git_revision"]
    spec = read_policy_spec(config.out / "merged")
    manifest_labels = json.loads((sim_dataset / "manifest.json").read_text())["config"]
    assert spec is not None and spec.plan_actions == manifest_labels["plan_actions"]
    assert spec.image_side_px == 224 and spec.execution == "stop_and_wait"
    assert spec.frame_position == "after_question", "backends prompt it as it was trained"
    final = metadata["final"]
    assert final["samples"] == 16 and 0.0 <= final["accuracy"] <= 1.0
    assert sum(sum(row.values()) for row in final["confusion"].values()) == 16

    longer = TrainConfig(
        **{**config.__dict__, "optim": OptimConfig(epochs=2, batch_size=16), "resume": True}
    )
    resumed = train(longer)
    assert "resuming LoRA fine-tune after epoch 1" in capsys.readouterr().out
    assert [h["epoch"] for h in resumed["history"]] == [1, 2]


def test_score_counts_parse_failures_of_an_untrained_model(sim_dataset, tiny_base):
    model = Idefics3ForConditionalGeneration.from_pretrained(tiny_base)
    processor = AutoProcessor.from_pretrained(tiny_base)
    metrics = score(model, processor, action_samples(sim_dataset, "val")[:8], 8, actions=True)
    assert metrics["accuracy"] == 0.0
    assert metrics["parse_failure_rate"] > 0.5, "a random model writes no valid actions"


@pytest.mark.parametrize("autocast", [True, False])
def test_bf16_autocast_computes_in_bf16_and_keeps_fp32_weights(tiny_base, tmp_path, autocast):
    from PIL import Image

    from litevla.model.prompt import DEFAULT_INSTRUCTION, action_question
    from litevla.training.data import Sample

    model = add_lora(Idefics3ForConditionalGeneration.from_pretrained(tiny_base), LoraConfig())
    processor = AutoProcessor.from_pretrained(tiny_base)
    Image.new("RGB", (224, 224), (200, 40, 40)).save(tmp_path / "frame.png")
    question = action_question(DEFAULT_INSTRUCTION)
    samples = [Sample(tmp_path / "frame.png", question, "forward_0.2_0.5s", False)] * 2
    seen: list[torch.dtype] = []
    projection = next(
        m for n, m in model.named_modules() if n.endswith("text_model.layers.0.mlp.up_proj")
    )
    projection.register_forward_hook(lambda module, args, output: seen.append(output.dtype))
    trainable = {n: p.detach().clone() for n, p in model.named_parameters() if p.requires_grad}
    optim = OptimConfig(epochs=1, batch_size=2, warmup_steps=1, bf16_autocast=autocast)
    fit(model, processor, samples, optim, seed=0, flip_prob=0.0, desc="step", evaluate=lambda e: {})
    assert seen == [torch.bfloat16 if autocast else torch.float32]
    after = dict(model.named_parameters())
    assert all(after[n].dtype == torch.float32 for n in trainable)
    assert any(not torch.equal(after[n], before) for n, before in trainable.items())


def test_added_tokens_need_a_tokenizer_that_has_them(tiny_base):
    processor = AutoProcessor.from_pretrained(tiny_base)
    model = Idefics3ForConditionalGeneration.from_pretrained(tiny_base)
    with pytest.raises(ValueError, match="lacks SmolVLM's added tokens"):
        add_lora(model, LoraConfig(train_added_tokens=True), processor.tokenizer)


@pytest.mark.slow
def test_added_tokens_train_in_the_embedding_and_the_head_and_merge(smolvlm_smollm2):
    from litevla.model.loading import load_model

    model, processor = load_model(smolvlm_smollm2)
    eou = processor.tokenizer.convert_tokens_to_ids("<end_of_utterance>")
    head = model.lm_head.weight.detach().clone()
    embedding = model.model.text_model.embed_tokens.weight.detach().clone()
    model = add_lora(model, LoraConfig(train_added_tokens=True), processor.tokenizer)
    names = [n for n, p in model.named_parameters() if p.requires_grad]
    assert any("trainable_tokens" in n and "lm_head" in n for n in names)
    assert any("trainable_tokens" in n and "embed_tokens" in n for n in names)
    ids = torch.tensor([[eou, *processor.tokenizer(" stop")["input_ids"], eou]])
    optimizer = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=1e-2)
    model(input_ids=ids, labels=ids).loss.backward()
    optimizer.step()
    merged = model.merge_and_unload()
    for before, after in (
        (head, merged.lm_head),
        (embedding, merged.model.text_model.embed_tokens),
    ):
        changed = (after.weight != before).any(1).nonzero().flatten().tolist()
        assert eou in changed and min(changed) >= 49_152, "only SmolVLM's added rows train"
