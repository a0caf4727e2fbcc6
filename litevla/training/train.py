"""LoRA fine-tuning on actions, and the one plain PyTorch loop both training stages use.

``fit`` trains whatever requires grad: the adapters here, the tiny base's caption stage in
:mod:`litevla.training.tiny_base`. Validation after every epoch scores exact-match action
accuracy by teacher forcing (greedy decoding reproduces the label exactly when every answer
token is the argmax), then decodes only the misses to fill the confusion matrix.
"""

from __future__ import annotations

import json
import math
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from litevla.actions import VERBS, ActionParseError, parse_plan
from litevla.config import to_json
from litevla.hardware import git_revision
from litevla.model.loading import saved_image_side
from litevla.model.prompt import (
    END_OF_UTTERANCE,
    FramePosition,
    action_question,
    generation_prompt,
    strip_answer,
)
from litevla.policy_spec import PolicySpec, recommended_execution, write_policy_spec
from litevla.training.card import write_model_card
from litevla.training.config import (
    SMOLLM2_SIM_BASE,
    TINY_BASE,
    LoraConfig,
    OptimConfig,
    TrainConfig,
)
from litevla.training.data import (
    IGNORE_INDEX,
    Sample,
    action_samples,
    collate,
    draw_flips,
    load_image,
)

INVALID = "invalid"
"""Confusion-matrix column for outputs that do not parse as an action."""
MAX_NEW_TOKENS = 64
"""Enough for the longest plan plus ``<end_of_utterance>`` in any tokenizer here (SmolLM2
spends one token per digit)."""


def policy_spec(
    manifest: dict[str, Any], merged: Path, frame_position: FramePosition
) -> PolicySpec:
    """What a policy trained on the dataset of ``manifest`` knows about itself: its labels'
    plan length, horizon and lookahead, its frame side and its prompt."""
    labels = manifest["config"]
    return PolicySpec(
        plan_actions=labels["plan_actions"],
        chunk_horizon_s=labels["chunk_horizon_s"],
        lookahead_s=labels["lookahead_s"],
        image_side_px=saved_image_side(merged),
        prompt=action_question("{instruction}"),
        execution=recommended_execution(labels["plan_actions"]),
        frame_position=frame_position,
    )


def _lr_at(step: int, total: int, optim: OptimConfig) -> float:
    if step < optim.warmup_steps:
        return optim.lr * (step + 1) / optim.warmup_steps
    progress = (step - optim.warmup_steps) / max(1, total - optim.warmup_steps)
    return optim.lr * 0.5 * (1 + math.cos(math.pi * min(1.0, progress)))


@torch.no_grad()
def answer_token_hits(model: Any, batch: dict[str, torch.Tensor]) -> torch.Tensor:
    """Per sample: whether every answer token is the model's argmax (teacher forcing)."""
    batch = {k: v.to(model.device) for k, v in batch.items()}
    labels = batch["labels"]
    logits = model(**{k: v for k, v in batch.items() if k != "labels"}).logits
    predicted = logits[:, :-1].argmax(dim=-1)
    target = labels[:, 1:]
    scored = target != IGNORE_INDEX
    return ((predicted == target) | ~scored).all(dim=1)


@torch.no_grad()
def generate_answers(
    model: Any,
    processor: Any,
    images: list[np.ndarray],
    questions: list[str],
    frame_position: FramePosition = "before_question",
) -> list[str]:
    """Greedy answers (separator and end-of-utterance stripped) for a batch of frames.

    Unconstrained, to see what the model itself writes; deployment goes through
    :mod:`litevla.runtime`, which decodes one frame at a time under the action grammar.
    """
    processor.tokenizer.padding_side = "left"
    texts = [generation_prompt(processor, question, frame_position) for question in questions]
    inputs = processor(
        text=texts, images=[[image] for image in images], return_tensors="pt", padding=True
    ).to(model.device)
    output = model.generate(
        **inputs,
        max_new_tokens=MAX_NEW_TOKENS,
        do_sample=False,
        eos_token_id=processor.tokenizer.convert_tokens_to_ids(END_OF_UTTERANCE),
        pad_token_id=processor.tokenizer.pad_token_id,
    )
    generated = output[:, inputs["input_ids"].shape[1] :]
    return [
        strip_answer(text)
        for text in processor.tokenizer.batch_decode(generated, skip_special_tokens=False)
    ]


def score(
    model: Any,
    processor: Any,
    samples: list[Sample],
    batch_size: int,
    actions: bool,
    frame_position: FramePosition = "before_question",
) -> dict[str, Any]:
    """Exact-match accuracy; for actions also per-class accuracy, confusion and parse failures."""
    model.eval()
    hits: list[bool] = []
    for start in range(0, len(samples), batch_size):
        batch = collate(processor, samples[start : start + batch_size], None, frame_position)
        hits += answer_token_hits(model, batch).tolist()
    metrics: dict[str, Any] = {"samples": len(samples), "accuracy": float(np.mean(hits))}
    if not actions:
        return metrics
    truth = [parse_plan(sample.answer)[0].verb for sample in samples]  # a plan's first verb
    predicted = list(truth)
    misses = [i for i, hit in enumerate(hits) if not hit]
    for start in range(0, len(misses), batch_size):
        chunk = misses[start : start + batch_size]
        answers = generate_answers(
            model,
            processor,
            [load_image(samples[i], flip=False)[0] for i in chunk],
            [samples[i].question for i in chunk],
            frame_position,
        )
        for i, answer in zip(chunk, answers, strict=True):
            try:
                predicted[i] = parse_plan(answer)[0].verb
            except ActionParseError:
                predicted[i] = INVALID
    pairs = Counter(zip(truth, predicted, strict=True))
    metrics["verb_accuracy"] = float(
        np.mean([t == p for t, p in zip(truth, predicted, strict=True)])
    )
    metrics["parse_failure_rate"] = predicted.count(INVALID) / len(samples)
    metrics["per_class_accuracy"] = {
        verb: float(np.mean([hit for hit, t in zip(hits, truth, strict=True) if t == verb]))
        for verb in VERBS
        if verb in truth
    }
    metrics["confusion"] = {
        verb: {column: pairs[(verb, column)] for column in (*VERBS, INVALID)} for verb in VERBS
    }
    return metrics


SAVE_EVERY_S = 600.0
"""Seconds of training between the states saved within an epoch, so that a run stopped
anywhere loses at most this much of it."""


def fit(
    model: Any,
    processor: Any,
    train: list[Sample],
    optim: OptimConfig,
    *,
    seed: int,
    flip_prob: float,
    desc: str,
    evaluate: Any,
    state_path: Path | None = None,
    accelerator: Any = None,
    save_every_s: float = SAVE_EVERY_S,
    frame_position: FramePosition = "before_question",
) -> list[dict[str, Any]]:
    """Train the parameters that require grad; ``evaluate(epoch)`` returns metrics per epoch.

    ``accelerator`` (an ``accelerate.Accelerator``; by default one on the CPU) places the
    model. Under ``accelerate launch`` or ``torchrun`` every process draws the same batch
    order and flips, trains on its share of each batch and averages gradients with the
    others, so a batch is ``optim.batch_size`` samples however many processes share it; the
    main process alone evaluates and saves. With ``state_path``, the trainable weights, the
    optimizer, both random generators (batch order and flips; dropout) and the place in the
    epoch are saved after each epoch and every ``save_every_s`` within one, and a run finding
    that file goes on from there: its weights end as an uninterrupted run's would.
    """
    if accelerator is None:
        from accelerate import Accelerator

        accelerator = Accelerator(cpu=True)
    rank, processes = accelerator.process_index, accelerator.num_processes
    params = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.AdamW(params, lr=optim.lr, weight_decay=optim.weight_decay)
    steps_per_epoch = math.ceil(len(train) / optim.batch_size)
    total_steps = math.ceil(optim.epochs * steps_per_epoch)
    epochs = math.ceil(total_steps / steps_per_epoch)
    history: list[dict[str, Any]] = []
    step, first_epoch, order, position = 0, 0, None, 0
    rng = np.random.default_rng(seed)
    if state_path is not None and state_path.exists():
        state = torch.load(state_path, weights_only=True)  # tensors, dicts, ints: no code
        trainable = {n: p for n, p in model.named_parameters() if p.requires_grad}
        for name, value in state["weights"].items():
            trainable[name].data.copy_(value)
        optimizer.load_state_dict(state["optimizer"])
        rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        step, first_epoch, history = state["step"], state["epoch"], state["history"]
        order, position = state["order"], state["position"]
        where = f"in epoch {first_epoch + 1}" if order is not None else f"after epoch {first_epoch}"
        print(f"resuming {desc} {where} (step {step})")
    wrapped, optimizer = accelerator.prepare(model, optimizer)

    def save(epoch: int, order: Any, position: int) -> None:
        """The state to go on from: ``epoch`` (0-based) at batch ``position`` of ``order``, or
        with ``order`` None, before it starts."""
        if state_path is None or not accelerator.is_main_process:
            return
        weights = {n: p.detach().clone() for n, p in model.named_parameters() if p.requires_grad}
        state = {
            "weights": weights,
            "optimizer": optimizer.state_dict(),
            "rng": rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "step": step,
            "epoch": epoch,
            "order": order,
            "position": position,
            "history": history,
        }
        torch.save(state, state_path.with_suffix(".partial"))
        state_path.with_suffix(".partial").replace(state_path)  # never half a state

    progress = tqdm(total=total_steps, initial=step, desc=desc, unit="step", disable=rank != 0)
    saved = time.perf_counter()
    for epoch in range(first_epoch, epochs):
        wrapped.train()
        if order is None:
            order, position = rng.permutation(len(train)).tolist(), 0
        seen, rate, started = 0, 0.0, time.perf_counter()
        for start in range(position, len(order), optim.batch_size):
            if step >= total_steps:
                break
            picked = [train[i] for i in order[start : start + optim.batch_size]]
            flips = draw_flips(picked, rng, flip_prob)
            if len(picked) < processes:  # a last batch too small to give each process one
                continue
            batch = collate(
                processor, picked[rank::processes], flips[rank::processes], frame_position
            )
            for group in optimizer.param_groups:
                group["lr"] = _lr_at(step, total_steps, optim)
            with torch.autocast(accelerator.device.type, torch.bfloat16, optim.bf16_autocast):
                loss = wrapped(**{k: v.to(accelerator.device) for k, v in batch.items()}).loss
            accelerator.backward(loss)
            accelerator.clip_grad_norm_(params, optim.grad_clip)
            optimizer.step()
            optimizer.zero_grad(set_to_none=True)
            step += 1
            seen += len(picked)
            rate = seen / (time.perf_counter() - started)
            progress.set_postfix(loss=f"{loss.item():.4f}", samples_s=f"{rate:.1f}")
            progress.update()
            if time.perf_counter() - saved >= save_every_s:
                save(epoch, order, start + optim.batch_size)
                saved = time.perf_counter()
        if accelerator.is_main_process:
            metrics = {"epoch": epoch + 1, "step": step, "samples_per_s": rate, **evaluate(epoch)}
            history.append(metrics)
            tqdm.write(f"{desc} epoch {epoch + 1}: {json.dumps(_headline(metrics))}")
        order = None
        save(epoch + 1, None, 0)
        saved = time.perf_counter()
        accelerator.wait_for_everyone()
    progress.close()
    return history


def _headline(metrics: dict[str, Any]) -> dict[str, Any]:
    keys = ("accuracy", "verb_accuracy", "parse_failure_rate", "samples_per_s")
    return {k: round(metrics[k], 4) for k in keys if k in metrics}


def add_lora(model: Any, lora: LoraConfig, tokenizer: Any = None) -> Any:
    """Wrap ``model`` with PEFT LoRA adapters (and a trainable vision tower if asked);
    ``tokenizer`` finds SmolVLM's added tokens for ``lora.train_added_tokens``."""
    from peft import LoraConfig as PeftLoraConfig
    from peft import get_peft_model

    from litevla.model.smolvlm import SMOLVLM_ADDED_TOKENS

    targets: list[str] | str = list(lora.target_modules)
    if lora.vision_tower != "lora":
        targets = rf".*text_model\..*\.({'|'.join(lora.target_modules)})$"
    added = None
    if lora.train_added_tokens:
        ids = tokenizer.convert_tokens_to_ids(list(SMOLVLM_ADDED_TOKENS))
        if tokenizer.unk_token_id in ids:
            raise ValueError("train_added_tokens: the tokenizer lacks SmolVLM's added tokens")
        added = {"embed_tokens": ids, "lm_head": ids}
    peft_config = PeftLoraConfig(
        r=lora.r,
        lora_alpha=lora.alpha,
        lora_dropout=lora.dropout,
        target_modules=targets,
        modules_to_save=["vision_model", "connector"] if lora.vision_tower == "full" else None,
        trainable_token_indices=added,
    )
    return get_peft_model(model, peft_config)


def train(config: TrainConfig, base: str | None = None, accelerator: Any = None) -> dict[str, Any]:
    """Algorithm 1 steps 5-6: LoRA-fine-tune ``base`` on the prepared ``config.dataset``.

    ``base`` is a hub id or a checkpoint folder (by default ``config.base``); the ``tiny``
    base and the default dataset are made by the recipe (:func:`litevla.recipe.train_policy`,
    which ``litevla train`` runs). Writes adapter, merged model and metadata to ``config.out``
    and returns the metadata; in a multi-process run only the main process writes and returns
    it (the others return an empty dict).
    """
    from accelerate import Accelerator

    from litevla.model.loading import load_model, set_image_side

    base = base or config.base
    if base in (TINY_BASE, SMOLLM2_SIM_BASE):
        raise ValueError(
            f"the {base} base is built by the recipe: run `litevla train` "
            "(litevla.recipe.train_policy), or pass the folder of a built base"
        )
    accelerator = accelerator or Accelerator(cpu=config.cpu)
    torch.manual_seed(config.seed)
    if config.threads:
        torch.set_num_threads(config.threads)
    model, processor = load_model(base)
    if config.image_side_px:
        set_image_side(model, processor, config.image_side_px)
    train_samples = action_samples(config.dataset, "train")
    val_samples = action_samples(config.dataset, "val")
    if config.eval_max_samples:
        picks = np.random.default_rng(config.seed).permutation(len(val_samples))
        val_samples = [val_samples[i] for i in sorted(picks[: config.eval_max_samples])]
    torch.manual_seed(config.seed)  # adapters start the same whether or not the base was just made
    total = sum(p.numel() for p in model.parameters())  # before PEFT copies modules_to_save
    model = add_lora(model, config.lora, processor.tokenizer)
    trainable = sum(p.numel() for p in model.parameters() if p.requires_grad)
    print(f"trainable: {trainable:,} parameters; the model has {total:,}")
    state_path = config.out / "train_state.pt"
    with accelerator.main_process_first():
        config.out.mkdir(parents=True, exist_ok=True)
        if not config.resume and accelerator.is_main_process:
            state_path.unlink(missing_ok=True)
    revision = git_revision()  # the code that trains, not what is checked out at the end
    started = time.perf_counter()
    history = fit(
        model,
        processor,
        train_samples,
        config.optim,
        seed=config.seed,
        flip_prob=config.hflip_prob,
        desc="LoRA fine-tune",
        evaluate=lambda epoch: score(
            model, processor, val_samples, config.eval_batch_size, True, config.frame_position
        ),
        state_path=state_path,
        accelerator=accelerator,
        frame_position=config.frame_position,
    )
    if not accelerator.is_main_process:
        return {}
    model.save_pretrained(config.out / "adapter")
    merged = model.merge_and_unload()
    merged.save_pretrained(config.out / "merged")
    processor.save_pretrained(config.out / "merged")
    manifest = json.loads((config.dataset / "manifest.json").read_text())
    write_policy_spec(
        config.out / "merged", policy_spec(manifest, config.out / "merged", config.frame_position)
    )
    metadata = {
        "base": base,
        "config": to_json(config),
        "dataset": str(config.dataset),
        "dataset_samples_sha256": manifest.get("samples_sha256"),
        "git_revision": revision,
        "train_samples": len(train_samples),
        "val_samples": len(val_samples),
        "trainable_parameters": trainable,
        "total_parameters": total,
        "train_seconds": round(time.perf_counter() - started, 1),
        "torch_threads": torch.get_num_threads(),
        "history": history,
        "final": history[-1],
    }
    (config.out / "metadata.json").write_text(json.dumps(metadata, indent=2) + "\n")
    print(f"wrote {write_model_card(config.out)}")
    return metadata
