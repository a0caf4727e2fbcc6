"""The tiny stand-in base: a SmolVLM-architecture model built and pre-trained offline.

The paper fine-tunes a *pretrained* SmolVLM. No pretrained weights can be downloaded where
LiteVLA is built, so :func:`init_tiny` builds a small Idefics3 model (SigLIP-style vision tower,
pixel-shuffle connector, Llama-style text model) whose BPE tokenizer is trained on the prompts,
captions and action strings used here, and :func:`pretrain_tiny_base` teaches it to describe
scenes: where each coloured cylinder is (left, slightly left, ahead, ... near or far, or not in
view) and whether the way ahead is clear. These are views of random poses in arenas whose seeds
never occur in the teleop data or the evaluation. A text-only "repeat after me" task teaches it
to write the action language's words and numbers (SmolVLM can write any text; a random lm_head
cannot), without tying any action to any image. LoRA then adapts this base to actions, as it
would SmolVLM. The recipe (:mod:`litevla.recipe`) builds it once and reuses it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from tqdm import tqdm

from litevla.actions import label_strings
from litevla.model.build import (
    TINY,
    VOCAB_MULTIPLE,
    prompt_corpus,
    save_random_checkpoint,
    train_tokenizer,
)
from litevla.model.loading import load_model
from litevla.model.prompt import answer_text
from litevla.sim.world import TARGET_COLOURS, SimConfig, obstacle_distance, wrap_angle
from litevla.training.config import (
    GroundingConfig,
    PretrainConfig,
    PretrainStageConfig,
    TrainConfig,
)
from litevla.training.data import caption_samples
from litevla.training.train import fit, score

SIDES = ("left", "slightly left", "ahead", "slightly right", "right")
NOT_IN_VIEW = "not in view"
WHERE_QUESTION = "Where is the {colour} cylinder?"
CLEAR_QUESTION = "Is the way ahead clear?"
REPEAT_QUESTION = "Repeat after me: {text}"
GROUNDING_METRICS = "grounding_metrics.json"


def tokenizer_corpus() -> list[str]:
    """Prompts, every action string at label resolution, and the pre-training captions."""
    captions = caption_corpus()
    return prompt_corpus() + [answer_text(text) for text in captions] + captions


def init_tiny(
    out: Path,
    vocab_size: int = 512,
    seed: int = 0,
    word_embedding_std: float = PretrainStageConfig.word_embedding_std,
) -> Path:
    """Write the tiny SmolVLM-architecture checkpoint (random weights) into ``out``."""
    tokenizer = train_tokenizer(tokenizer_corpus(), vocab_size)
    padded = -(-len(tokenizer) // VOCAB_MULTIPLE) * VOCAB_MULTIPLE
    return save_random_checkpoint(TINY, tokenizer, padded, out, seed, word_embedding_std)


def repeat_table(images: list[str], count: int, seed: int) -> pd.DataFrame:
    """``count`` "repeat after me" rows, each on a random one of ``images``."""
    rng = np.random.default_rng(seed)
    actions = label_strings()
    rows = []
    for _ in range(count):
        text = actions[rng.integers(len(actions))]
        image = images[rng.integers(len(images))]
        rows.append({"image": image, "question": REPEAT_QUESTION.format(text=text), "answer": text})
    return pd.DataFrame(rows)


def caption_corpus() -> list[str]:
    """Every question and answer the captions can contain (for the tokenizer)."""
    answers = [f"{side}, {distance}" for side in SIDES for distance in ("near", "far")]
    questions = [WHERE_QUESTION.format(colour=colour) for colour in TARGET_COLOURS]
    repeats = [REPEAT_QUESTION.format(text=text) for text in label_strings()]
    return [*questions, CLEAR_QUESTION, *answers, NOT_IN_VIEW, "clear", "blocked", *repeats]


def describe_cylinder(
    bearing: float, distance: float, visible: bool, config: PretrainConfig
) -> str:
    """Caption for one cylinder seen at ``bearing`` rad (CCW, so left is positive)."""
    if not visible:
        return NOT_IN_VIEW
    magnitude = abs(bearing)
    if magnitude < config.ahead_within_rad:
        side = "ahead"
    elif magnitude < config.slightly_within_rad:
        side = "slightly left" if bearing > 0 else "slightly right"
    else:
        side = "left" if bearing > 0 else "right"
    return f"{side}, {'near' if distance < config.near_within_m else 'far'}"


def _view_pose(
    sim: object, config: PretrainConfig, rng: np.random.Generator
) -> tuple[float, float, float]:
    """A free pose that mostly looks at a cylinder from near or far, else anywhere."""
    arena, radius = sim.arena, sim.config.base_radius_m
    half = arena.size_m / 2 - radius
    while True:
        if rng.random() < config.look_at_prob:
            cylinder = arena.cylinders[rng.integers(len(arena.cylinders))]
            distance = cylinder.radius + rng.uniform(*config.look_distance_m)
            angle = rng.uniform(-math.pi, math.pi)
            x, y = cylinder.x + distance * math.cos(angle), cylinder.y + distance * math.sin(angle)
            yaw = angle + math.pi + rng.normal(0.0, config.look_jitter_rad)
        else:
            x, y = rng.uniform(-half, half, 2)
            yaw = rng.uniform(-math.pi, math.pi)
        gap = obstacle_distance(arena, np.array([x]), np.array([y]), True)[0]
        if max(abs(x), abs(y)) < half and gap > radius + 0.02:
            return float(x), float(y), float(wrap_angle(yaw))


def render_captions(out: Path, config: PretrainConfig, sim_config: SimConfig) -> pd.DataFrame:
    """Render captioned views into ``out/frames`` and return the table (image, question, answer).

    Paths in the table are relative to ``out``. Each view gets a row per visible cylinder, one
    for a cylinder out of view (if any) and one for the clearance ahead; the "repeat after me"
    rows follow.
    """
    from PIL import Image

    from litevla.sim.robot import TurtleBotSim

    (out / "frames").mkdir(parents=True, exist_ok=True)
    half_fov = math.radians(sim_config.camera_fovy_deg) / 2
    rows = []
    for arena_index in range(config.arenas):
        seed = config.first_seed + arena_index
        rng = np.random.default_rng(seed)
        with TurtleBotSim(seed, sim_config) as sim:
            for view in range(config.views_per_arena):
                x, y, yaw = _view_pose(sim, config, rng)
                sim.place(x, y, yaw)
                file = f"frames/{seed:06d}_{view:03d}.png"
                Image.fromarray(sim.render()).save(out / file, compress_level=1)
                hidden = []
                for cylinder in sim.arena.cylinders:
                    bearing = wrap_angle(math.atan2(cylinder.y - y, cylinder.x - x) - yaw)
                    distance = math.hypot(cylinder.x - x, cylinder.y - y) - cylinder.radius
                    in_fov = abs(bearing) < half_fov - math.atan2(cylinder.radius, distance + 0.1)
                    # clearance is from the rim; a hit on this very cylinder still sees it
                    free = sim.clearance(bearing) + sim_config.base_radius_m
                    visible = in_fov and free >= distance - 0.05
                    question = WHERE_QUESTION.format(colour=cylinder.colour)
                    row = {
                        "image": file,
                        "question": question,
                        "answer": describe_cylinder(bearing, distance, visible, config),
                    }
                    (rows if visible else hidden).append(row)
                if hidden:  # one unseen cylinder per view keeps "not in view" a minority
                    rows.append(hidden[rng.integers(len(hidden))])
                clear = sim.clearance(0.0) >= config.blocked_within_m
                rows.append(
                    {
                        "image": file,
                        "question": CLEAR_QUESTION,
                        "answer": "clear" if clear else "blocked",
                    }
                )
    views = pd.DataFrame(rows)
    repeats = repeat_table(
        sorted(views["image"].unique()), config.repeat_samples, config.first_seed
    )
    table = pd.concat([views, repeats], ignore_index=True)
    table.to_parquet(out / "captions.parquet", index=False)
    return table


def where_labels(table: pd.DataFrame) -> tuple[dict[str, list[int]], list[str]]:
    """Per caption view, the index of each colour's "Where" answer (in :data:`TARGET_COLOURS`
    order; "not in view" for a colour the view has no caption of), and the answers."""
    where = table[table["question"].str.startswith("Where")]
    answers = sorted(set(caption_corpus()) & set(where["answer"]) | {NOT_IN_VIEW})
    colours = list(TARGET_COLOURS)
    labels: dict[str, list[int]] = {}
    rows = zip(where["image"], where["question"], where["answer"], strict=True)
    for image, question, answer in rows:
        row = labels.setdefault(image, [answers.index(NOT_IN_VIEW)] * len(colours))
        row[colours.index(question.split()[3])] = answers.index(answer)
    return labels, answers


def _view_batch(
    processor: Any, root: Path, labels: dict[str, list[int]], names: list[str]
) -> tuple[torch.Tensor, torch.Tensor]:
    """Pixel values of the caption views ``names`` and their per-colour answer indices."""
    from PIL import Image

    frames = [[np.asarray(Image.open(root / name).convert("RGB"))] for name in names]
    pixels = processor.image_processor(frames, return_tensors="pt")["pixel_values"][:, 0]
    return pixels, torch.tensor([labels[name] for name in names])


def _probe_views(labels: dict[str, list[int]], held_out: set[str]) -> tuple[list[str], list[str]]:
    """A probe's training views and up to 256 of the ``held_out`` ones to score it on."""
    images = sorted(labels)
    train = [image for image in images if image not in held_out]
    return train, [image for image in images if image in held_out][:256]


def _probe_accuracy(logits: torch.Tensor, target: torch.Tensor, unseen: int) -> dict[str, float]:
    predicted = logits.argmax(-1)
    seen = target != unseen
    return {
        "probe_accuracy": float((predicted == target).float().mean()),
        "probe_accuracy_visible": float((predicted[seen] == target[seen]).float().mean()),
    }


def train_vision_tower(
    vision: Any,
    processor: Any,
    root: Path,
    table: pd.DataFrame,
    held_out: set[str],
    steps: int,
    lr: float,
    batch_size: int,
    seed: int,
) -> dict[str, float]:
    """Supervise the vision tower directly on where each colour is, through a linear probe.

    SmolVLM's SigLIP tower was pretrained on its own before it met the language model; this
    is the simulator's stand-in. The signal through the language model alone is too weak
    for a random tower to learn grounding in minutes, while a linear read-out of the patch
    features learns it quickly. The probe is discarded afterwards. Returns held-out accuracy.
    """
    labels, answers = where_labels(table)
    train, val = _probe_views(labels, held_out)
    colours = len(TARGET_COLOURS)
    first = _view_batch(processor, root, labels, train[:1])[0]
    probe_inputs = vision(pixel_values=first).last_hidden_state.flatten(1).shape[1]
    probe = torch.nn.Linear(probe_inputs, colours * len(answers))
    optimizer = torch.optim.AdamW([*vision.parameters(), *probe.parameters()], lr=lr)
    rng = np.random.default_rng(seed)
    vision.train()
    for _ in tqdm(range(steps), desc="pre-train vision tower", unit="step"):
        names = [train[i] for i in rng.integers(0, len(train), batch_size)]
        pixels, target = _view_batch(processor, root, labels, names)
        logits = probe(vision(pixel_values=pixels).last_hidden_state.flatten(1))
        loss = torch.nn.functional.cross_entropy(logits.view(-1, len(answers)), target.view(-1))
        loss.backward()
        optimizer.step()
        optimizer.zero_grad(set_to_none=True)
    vision.eval()
    pixels, target = _view_batch(processor, root, labels, val)
    with torch.no_grad():
        logits = probe(vision(pixel_values=pixels).last_hidden_state.flatten(1))
    return _probe_accuracy(
        logits.view(-1, colours, len(answers)), target, answers.index(NOT_IN_VIEW)
    )


class ColourReadout(torch.nn.Module):
    """Attention from a learned query per colour over image tokens, to that colour's answer.

    The shape of what a language model can do with image tokens: a query (from the named
    colour) weighs the tokens by their keys, and it gets the weighted sum of their values.
    Keys and values see only each token's content, as an attention layer's do.
    """

    def __init__(self, width: int, colours: int, answers: int, heads: int, head_dim: int) -> None:
        super().__init__()
        self.heads, self.head_dim = heads, head_dim
        # unit-scale queries: drawn at 0.1 the attention stays near uniform and learns little
        self.queries = torch.nn.Parameter(torch.randn(colours, heads, head_dim))
        self.keys = torch.nn.Linear(width, heads * head_dim, bias=False)
        self.values = torch.nn.Linear(width, heads * head_dim, bias=False)
        self.out = torch.nn.Linear(heads * head_dim, answers)

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        """``tokens`` (batch, tokens, width) to logits (batch, colours, answers)."""
        batch, count, _ = tokens.shape
        keys = self.keys(tokens).view(batch, count, self.heads, self.head_dim)
        values = self.values(tokens).view(batch, count, self.heads, self.head_dim)
        weights = torch.einsum("chd,bthd->bcht", self.queries, keys) / math.sqrt(self.head_dim)
        read = torch.einsum("bcht,bthd->bchd", weights.softmax(-1), values)
        return self.out(read.flatten(2))


def ground_image_tokens(
    model: Any,
    processor: Any,
    root: Path,
    table: pd.DataFrame,
    held_out: set[str],
    config: GroundingConfig,
    seed: int,
) -> dict[str, float]:
    """Train ``model``'s tower and connector until attention on its image tokens finds each
    colour and reads where it is: the form in which the language model must read them.

    Tokens that a linear probe with a weight per token slot can place need not say where they
    are, since the slot says it; attention's values carry only what a token holds. So the
    read-out here is :class:`ColourReadout` on the tokens as the language model's first layer
    normalises them, and a head shared by all tokens also learns each token's row and column
    from its content. Behind the new connector of a base on SmolLM2 this is what let its
    adapters pick the side of the colour an instruction names (docs/notes.md). The read-out
    and position head are discarded. Returns the read-out's held-out accuracy.
    """
    labels, answers = where_labels(table)
    train, val = _probe_views(labels, held_out)
    vision, connector = model.model.vision_model, model.model.connector
    norm = model.model.text_model.layers[0].input_layernorm
    width = model.config.text_config.hidden_size
    readout = ColourReadout(width, len(TARGET_COLOURS), len(answers), config.heads, config.head_dim)

    def tokens(pixels: torch.Tensor) -> torch.Tensor:
        return norm(connector(vision(pixel_values=pixels).last_hidden_state))

    with torch.no_grad():
        first = tokens(_view_batch(processor, root, labels, train[:1])[0])
    side = math.isqrt(first.shape[1])
    if side * side != first.shape[1]:
        raise ValueError(f"{first.shape[1]} image tokens are not a square grid")
    position = torch.nn.Linear(width, 2 * side)
    cells = torch.arange(side * side)
    trained = [*vision.parameters(), *connector.parameters()]
    probes = [*readout.parameters(), *position.parameters()]
    optimizer = torch.optim.AdamW([*trained, *probes], lr=config.lr)
    rng = np.random.default_rng(seed)
    norm_trains = norm.weight.requires_grad
    norm.requires_grad_(False)
    vision.train()
    for _ in tqdm(range(config.steps), desc="ground image tokens", unit="step"):
        names = [train[i] for i in rng.integers(0, len(train), config.batch_size)]
        pixels, target = _view_batch(processor, root, labels, names)
        grid = tokens(pixels)
        where = readout(grid).reshape(-1, len(answers))
        place = position(grid).reshape(-1, 2, side)
        loss = (
            torch.nn.functional.cross_entropy(where, target.view(-1))
            + torch.nn.functional.cross_entropy(place[:, 0], (cells % side).repeat(len(names)))
            + torch.nn.functional.cross_entropy(place[:, 1], (cells // side).repeat(len(names)))
        )
        loss.backward()
        torch.nn.utils.clip_grad_norm_([*trained, *probes], 1.0)
        optimizer.step()
        optimizer.zero_grad(set_to_none=True)
    vision.eval()
    norm.requires_grad_(norm_trains)
    pixels, target = _view_batch(processor, root, labels, val)
    with torch.no_grad():
        logits = readout(tokens(pixels))
    return _probe_accuracy(logits, target, answers.index(NOT_IN_VIEW))


def caption_views(base: Path) -> Path:
    """Where the tiny base saved in ``base`` keeps the caption views it was trained on."""
    return base.with_name(base.name + "-captions")


def held_out_views(table: pd.DataFrame) -> set[str]:
    """The last tenth of the caption views, by name: never trained on by a caption or probe."""
    images = sorted(table["image"].unique())
    return set(images[-len(images) // 10 :])


def ground_saved_base(base: Path, captions: Path, config: GroundingConfig, seed: int) -> dict:
    """:func:`ground_image_tokens` on the base saved in ``base``, with the tiny base's caption
    views in ``captions``; saves the base again and the read-out's accuracy beside it."""
    torch.manual_seed(seed)
    model, processor = load_model(base)
    table = pd.read_parquet(captions / "captions.parquet")
    metrics = ground_image_tokens(
        model, processor, captions, table, held_out_views(table), config, seed
    )
    print(f"image-token read-out on held-out views: {json.dumps(metrics)}")
    model.save_pretrained(base)
    (base / GROUNDING_METRICS).write_text(json.dumps(metrics, indent=2) + "\n")
    return metrics


def pretrain_tiny_base(config: TrainConfig, accelerator: Any = None) -> dict[str, Any]:
    """Build the tiny base and pre-train it on simulator captions into ``config.pretrain.out``.

    Renders the captions beside it (``-captions``) and keeps the random start (``-random``);
    returns the vision probe's and the caption stage's metrics, also saved there.
    """
    stage = config.pretrain
    if config.threads:
        torch.set_num_threads(config.threads)
    random_base = init_tiny(
        stage.out.with_name(stage.out.name + "-random"),
        word_embedding_std=stage.word_embedding_std,
    )
    captions_dir = caption_views(stage.out)
    print(f"rendering {stage.captions.arenas * stage.captions.views_per_arena} caption views")
    table = render_captions(captions_dir, stage.captions, SimConfig())
    held_out_names = held_out_views(table)
    held_out = table["image"].isin(held_out_names)
    is_caption = ~table["question"].str.startswith("Repeat")
    train = caption_samples(table[~(held_out & is_caption)], captions_dir)
    val = caption_samples(table[held_out & is_caption], captions_dir)[:512]
    model, processor = load_model(random_base)
    probe: dict[str, float] = {}
    if stage.vision_steps:
        vision = model.model.vision_model
        probe = train_vision_tower(
            vision,
            processor,
            captions_dir,
            table,
            held_out_names,
            stage.vision_steps,
            stage.vision_lr,
            stage.vision_batch_size,
            config.seed,
        )
        print(f"vision tower probe on held-out views: {json.dumps(probe)}")
        vision.requires_grad_(False)  # the language model learns to read the features it has
    history = fit(
        model,
        processor,
        train,
        stage.optim,
        seed=config.seed,
        flip_prob=0.0,
        desc="pre-train tiny base",
        evaluate=lambda epoch: score(model, processor, val, config.eval_batch_size, False),
        accelerator=accelerator,
    )
    model.save_pretrained(stage.out)
    processor.save_pretrained(stage.out)
    metrics = {"vision_probe": probe, "captions": history}
    (stage.out / "pretrain_metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    return metrics
