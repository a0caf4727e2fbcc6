"""The transformers backends on the overfit tiny policy: same answers, grammar always holds."""

import shutil
import sys

import bitsandbytes as bnb
import pytest
import torch

from litevla.actions import STOP
from litevla.model.prompt import DEFAULT_INSTRUCTION, action_question, generation_prompt
from litevla.policy_spec import PolicySpec, read_policy_spec, write_policy_spec
from litevla.runtime import PolicyConfig, load_policy, torch_backend
from litevla.runtime.openvino_vision import OpenVINOVisionTower
from litevla.runtime.quantize import quantize, saved_mode, weight_bytes
from litevla.runtime.torch_backend import Int4Embedding, Int8Linear, load_backend
from litevla.training.train import generate_answers

from ..overfit import SCENES, assert_max_actions_hold, rambling_base, scene

TORCH_BACKENDS = (
    "torch",
    "torch-bf16",
    "torch-int8",
    "torch-int8-openvino",
    "bnb-hybrid",
    "bnb-nf4",
)


@pytest.mark.parametrize("backend", TORCH_BACKENDS)
def test_every_backend_gives_the_learned_action_with_a_latency_split(tiny_policy, backend):
    policy = load_policy(PolicyConfig(backend=backend, checkpoint=tiny_policy, threads=2))
    for name, (_, action) in SCENES.items():
        prediction = policy.predict(scene(name, seed=99), DEFAULT_INSTRUCTION)
        assert prediction.parsed and prediction.text == action, (name, prediction)
    assert set(prediction.latency_s) == {"preprocess", "vision", "prefill", "decode", "total"}
    assert all(value > 0 for value in prediction.latency_s.values())


def test_the_backend_prompts_the_frame_where_the_policy_json_says(
    tiny_policy, tmp_path, monkeypatch
):
    prompts = []

    def spy(*args):
        prompts.append(generation_prompt(*args))
        return prompts[-1]

    monkeypatch.setattr(torch_backend, "generation_prompt", spy)
    checkpoint = tmp_path / "policy"
    shutil.copytree(tiny_policy, checkpoint)
    question = action_question("{instruction}")
    spec = PolicySpec(1, 0.5, 0.0, 224, question, "stop_and_wait", "after_question")
    write_policy_spec(checkpoint, spec)
    for folder in (tiny_policy, checkpoint):
        load_policy(PolicyConfig(checkpoint=folder)).predict(scene("red"), DEFAULT_INSTRUCTION)
    frame_first = [
        prompt.index("<image>") < prompt.index(DEFAULT_INSTRUCTION) for prompt in prompts
    ]
    assert read_policy_spec(tiny_policy) is None and frame_first == [True, False]


def test_constrained_and_plain_greedy_agree_when_the_model_is_valid(tiny_policy):
    plain = load_policy(PolicyConfig(checkpoint=tiny_policy, constrained=False))
    constrained = load_policy(PolicyConfig(checkpoint=tiny_policy))
    for name in SCENES:
        image = scene(name, seed=7)
        (reference,) = generate_answers(
            plain.model, plain.processor, [image], [action_question(DEFAULT_INSTRUCTION)]
        )
        assert plain.predict(image, DEFAULT_INSTRUCTION).text == reference
        assert constrained.predict(image, DEFAULT_INSTRUCTION).text == reference


def test_an_untrained_model_fails_to_parse_unless_constrained(tiny_policy):
    base = tiny_policy.parent / "base"
    raw = load_policy(PolicyConfig(checkpoint=base, constrained=False)).predict(
        scene("red"), DEFAULT_INSTRUCTION
    )
    assert not raw.parsed and raw.plan == (STOP,) and raw.error
    constrained = load_policy(PolicyConfig(checkpoint=base)).predict(
        scene("red"), DEFAULT_INSTRUCTION
    )
    assert constrained.parsed


def test_max_actions_holds_an_untrained_model_to_that_many_actions(tmp_path):
    config = PolicyConfig(checkpoint=rambling_base(tmp_path / "base"), threads=2)
    assert_max_actions_hold(config)


def test_hybrid_keeps_the_connector_and_lm_head_fp32_and_nf4_does_not(tiny_policy, tmp_path):
    hybrid = load_policy(PolicyConfig(backend="bnb-hybrid", checkpoint=tiny_policy)).model
    full = load_policy(PolicyConfig(backend="bnb-nf4", checkpoint=tiny_policy)).model
    for model, quantized_head in ((hybrid, False), (full, True)):
        head = (model.lm_head, model.model.connector.modality_projection.proj)
        assert all(isinstance(m, bnb.nn.Linear4bit) == quantized_head for m in head)
        attention = model.model.text_model.layers[0].self_attn.q_proj
        assert isinstance(attention, bnb.nn.Linear4bit)
        assert attention.support_avx512bf16_for_cpu is False, "FP32 compute unless asked"
        assert head[0].weight.dtype in ((torch.uint8,) if quantized_head else (torch.float32,))
    assert weight_bytes(full) < weight_bytes(hybrid)


@pytest.mark.parametrize("mode", ["hybrid", "nf4"])
def test_quantize_saves_a_folder_that_loads_to_the_same_answers(tiny_policy, tmp_path, mode):
    out = quantize(tiny_policy, mode, tmp_path / mode)
    assert saved_mode(out) == mode and saved_mode(tiny_policy) is None
    with_spec = tmp_path / "with_policy_json"
    shutil.copytree(tiny_policy, with_spec)
    spec = PolicySpec(2, 3.0, 0.0, 224, action_question("{instruction}"), "latency_aware")
    write_policy_spec(with_spec, spec)
    assert read_policy_spec(quantize(with_spec, mode, tmp_path / "quantized")) == spec
    on_load = load_policy(PolicyConfig(backend=f"bnb-{mode}", checkpoint=tiny_policy))
    saved = load_policy(PolicyConfig(backend=f"bnb-{mode}", checkpoint=out))
    for name in SCENES:
        image = scene(name, seed=3)
        assert (
            saved.predict(image, DEFAULT_INSTRUCTION).text
            == on_load.predict(image, DEFAULT_INSTRUCTION).text
        )
    other = "nf4" if mode == "hybrid" else "hybrid"
    with pytest.raises(ValueError, match=f"holds a '{mode}' model"):
        load_policy(PolicyConfig(backend=f"bnb-{other}", checkpoint=out))


def test_int4_embedding_rows_are_within_half_a_step_of_the_table():
    weight = torch.randn(50, 64) * torch.linspace(0.01, 3.0, 50)[:, None]
    table = Int4Embedding(weight)
    ids = torch.tensor([[0, 7, 49], [49, 3, 3]])
    looked_up = table(ids)
    assert looked_up.shape == (2, 3, 64)
    step = table.scale.float().repeat_interleave(Int4Embedding.GROUP, dim=1).reshape(50, 64)
    error = (looked_up - weight[ids]).abs()
    assert (error <= step[ids] / 2 + 1e-3 * weight[ids].abs() + 1e-6).all()
    stored = sum(buffer.numel() * buffer.element_size() for buffer in table.buffers())
    assert stored == weight.numel() * (1 / 2 + 4 / Int4Embedding.GROUP)  # codes, fp16 scale and low
    with pytest.raises(ValueError, match="width 40 is not a multiple of 32"):
        Int4Embedding(torch.zeros(3, 40))


@pytest.mark.parametrize("width", [96, 100])
@pytest.mark.parametrize("rows", [1, Int8Linear.FEW_ROWS, 200])
def test_int8_linear_matches_its_bf16_layer_on_few_and_many_rows(width, rows):
    torch.manual_seed(0)
    layer = torch.nn.Linear(width, 48).to(torch.bfloat16)
    quantized = Int8Linear(layer.weight, layer.bias)
    assert quantized.weight.dtype == torch.int8 and quantized.kernel == (width == 96)
    x = torch.randn(2, rows, width, dtype=torch.bfloat16)
    out = quantized(x)
    assert out.shape == (2, rows, 48) and out.dtype == torch.bfloat16
    reference = layer(x).float()
    assert (out.float() - reference).abs().max() <= 0.02 * reference.abs().max()


def test_int8_backend_quantizes_every_linear_and_the_word_embeddings(tiny_policy):
    model = load_policy(PolicyConfig(backend="torch-int8", checkpoint=tiny_policy)).model
    assert isinstance(model.get_input_embeddings(), Int4Embedding)
    assert isinstance(model.lm_head, Int8Linear)
    assert not any(isinstance(m, torch.nn.Linear) for m in model.modules())


def test_int8_quantizes_a_long_table_in_blocks_as_it_would_whole():
    torch.manual_seed(0)
    weight = torch.randn(9000, 64, dtype=torch.bfloat16)  # three blocks of rows
    whole = weight.float()
    scale = (whole.abs().amax(1) / 127).clamp(min=1e-12)
    layer = Int8Linear(weight)
    assert torch.equal(layer.weight, (whole / scale[:, None]).round().to(torch.int8))
    assert torch.equal(layer.scale, scale.to(torch.bfloat16))
    table = Int4Embedding(weight)
    assert table.codes.shape == (9000, 32) and table.scale.shape == (9000, 2, 1)
    assert torch.equal(table.codes[4096:], Int4Embedding(weight[4096:]).codes)


@pytest.mark.parametrize(
    ("dtype", "int8"), [("bfloat16", False), ("bfloat16", True), ("float32", True)]
)
def test_reduced_loads_tensor_by_tensor_to_what_converting_the_whole_model_gives(
    tiny_policy, dtype, int8
):
    from litevla.model.loading import load_model
    from litevla.runtime.torch_backend import load_reduced

    reference = load_model(tiny_policy, dtype)[0]
    for name, module in list(reference.named_modules()):
        if int8 and isinstance(module, torch.nn.Linear):
            parent, _, child = name.rpartition(".")
            setattr(reference.get_submodule(parent), child, Int8Linear(module.weight, module.bias))
    if int8:
        reference.set_input_embeddings(Int4Embedding(reference.get_input_embeddings().weight))
    loaded = load_reduced(tiny_policy, getattr(torch, dtype), int8)[0]
    expected, found = dict(reference.named_buffers()), dict(loaded.named_buffers())
    expected |= dict(reference.named_parameters())
    found |= dict(loaded.named_parameters())
    assert sorted(found) == sorted(expected)
    for name, tensor in expected.items():
        assert found[name].dtype == tensor.dtype and torch.equal(found[name], tensor), name


def test_int8_quantizes_a_head_tied_to_the_word_embeddings_from_them(tiny_policy, tmp_path):
    from litevla.model.loading import load_model
    from litevla.runtime.torch_backend import load_reduced

    model, processor = load_model(tiny_policy)
    model.config.tie_word_embeddings = True
    model.lm_head.weight = model.get_input_embeddings().weight
    model.save_pretrained(tmp_path / "tied")
    processor.save_pretrained(tmp_path / "tied")
    loaded = load_reduced(tmp_path / "tied", torch.bfloat16, int8=True)[0]
    expected = Int8Linear(model.get_input_embeddings().weight.to(torch.bfloat16))
    assert torch.equal(loaded.lm_head.weight, expected.weight)
    assert torch.equal(loaded.lm_head.scale, expected.scale)


def test_int8_refuses_a_checkpoint_missing_a_tensor_naming_it(tiny_policy, tmp_path):
    import shutil

    from safetensors.torch import load_file, save_file

    from litevla.runtime.torch_backend import load_reduced

    broken = tmp_path / "broken"
    shutil.copytree(tiny_policy, broken)
    tensors = load_file(broken / "model.safetensors")
    gone = next(name for name in tensors if name.endswith("q_proj.weight"))
    del tensors[gone]
    save_file(tensors, broken / "model.safetensors", metadata={"format": "pt"})
    with pytest.raises(ValueError, match=rf"lacks the tensors {gone}"):
        load_reduced(broken, torch.bfloat16, int8=True)


def test_openvino_tower_computes_what_the_int8_tower_does_and_keeps_its_size(tiny_policy):
    int8 = load_policy(PolicyConfig(backend="torch-int8", checkpoint=tiny_policy, threads=2))
    compiled = load_policy(
        PolicyConfig(backend="torch-int8-openvino", checkpoint=tiny_policy, threads=2)
    )
    tower = compiled.model.model.vision_model
    assert isinstance(tower, OpenVINOVisionTower) and not list(tower.parameters())
    side = int8.model.config.vision_config.image_size
    pixels = torch.rand(2, 3, side, side, generator=torch.Generator().manual_seed(0)) * 2 - 1
    pixels = pixels.to(int8.model.dtype)  # bf16, or fp32 on a CPU without bf16
    with torch.inference_mode():
        reference = int8.model.model.vision_model(pixel_values=pixels)
        out = tower(pixels).last_hidden_state.float()
    reference = reference.last_hidden_state.float()
    assert out.shape == reference.shape
    assert float((out - reference).norm() / reference.norm()) < 0.02  # bf16 rounding apart
    assert weight_bytes(compiled.model) == pytest.approx(weight_bytes(int8.model), rel=0.01)
    with pytest.raises(ValueError, match=f"compiled for 3x{side}x{side} frames"):
        tower(torch.zeros(1, 3, side + 16, side + 16))
    with pytest.raises(ValueError, match="unpadded frames"):
        tower(pixels[:1], patch_attention_mask=torch.zeros(1, 2, 2, dtype=torch.bool))


def test_reduced_loading_leaves_the_module_it_is_told_to_without_weights(tiny_policy):
    from litevla.runtime.torch_backend import load_reduced

    model = load_reduced(tiny_policy, torch.bfloat16, int8=True, without="model.vision_model")[0]
    tower = [t for n, t in model.named_parameters() if n.startswith("model.vision_model.")]
    rest = [t for n, t in model.named_parameters() if not n.startswith("model.vision_model.")]
    assert tower and all(t.is_meta for t in tower)
    assert rest and not any(t.is_meta for t in rest)


def test_openvino_tower_is_converted_once_per_checkpoint_in_a_child(
    tiny_policy, tmp_path, monkeypatch
):
    import os
    import shutil
    import subprocess

    from litevla.runtime import openvino_vision

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    checkpoint = tmp_path / "policy"
    shutil.copytree(tiny_policy, checkpoint)
    children = []
    run = subprocess.run
    monkeypatch.setattr(subprocess, "run", lambda *a, **k: children.append(a) or run(*a, **k))
    folder = openvino_vision.converted_tower(checkpoint, "fp32")
    assert len(children) == 1 and (folder / "tower.xml").exists()
    assert openvino_vision.converted_tower(checkpoint, "fp32") == folder
    assert len(children) == 1  # cached
    weights = checkpoint / "model.safetensors"
    os.utime(weights, ns=(weights.stat().st_atime_ns, weights.stat().st_mtime_ns + 1))
    assert openvino_vision.converted_tower(checkpoint, "fp32") != folder  # retrained
    (checkpoint / "model.safetensors").write_bytes(b"not a model")
    with pytest.raises(RuntimeError, match=f"converting the vision tower of {checkpoint}"):
        openvino_vision.converted_tower(checkpoint, "fp32")
    assert not list((tmp_path / "cache" / "openvino").glob("*.partial"))


def test_openvino_backend_without_openvino_says_what_to_install(tiny_policy, monkeypatch):
    monkeypatch.setitem(sys.modules, "openvino", None)
    with pytest.raises(ModuleNotFoundError, match=r"pip install 'litevla\[openvino\]'"):
        load_policy(PolicyConfig(backend="torch-int8-openvino", checkpoint=tiny_policy))


@pytest.mark.parametrize(("compute", "dtype"), [("fp32", "float32"), ("bf16", "bfloat16")])
def test_int8_computes_in_the_precision_its_config_chooses(tiny_policy, compute, dtype):
    model = load_backend(
        PolicyConfig(backend="torch-int8", checkpoint=tiny_policy, int8_compute=compute)
    )[0]
    assert model.model.text_model.norm.weight.dtype == getattr(torch, dtype)
    assert model.lm_head.scale.dtype == getattr(torch, dtype)


def test_unknown_backend_is_named():
    with pytest.raises(ValueError, match=r"backend must be one of torch, .*not 'onnx'"):
        PolicyConfig(backend="onnx")


def test_each_backends_stated_precision_by_part_is_what_loads(tiny_policy):
    import torch

    from litevla.model.loading import load_model
    from litevla.runtime.config import PARTS, PRECISION_BY_PART
    from litevla.runtime.quantize import load_bnb
    from litevla.runtime.torch_backend import load_reduced

    def parts(model):
        inner = model.model
        return (
            model.get_input_embeddings(),
            inner.vision_model.encoder.layers[0].self_attn.q_proj,
            inner.connector.modality_projection.proj,
            inner.text_model.layers[0].self_attn.q_proj,
            model.lm_head,
        )

    def described(module):
        kind = type(module).__name__
        if kind == "Linear4bit":
            return "NF4, fp32 compute"
        if kind == "Int4Embedding":
            return "4-bit"
        if kind == "Int8Linear":
            return "int8 weights, bf16 or fp32 compute"
        return {torch.float32: "fp32", torch.bfloat16: "bf16"}[module.weight.dtype]

    loaded = {
        "torch": load_model(tiny_policy, "float32")[0],
        "torch-bf16": load_reduced(tiny_policy, torch.bfloat16)[0],
        "torch-int8": load_reduced(tiny_policy, torch.float32, int8=True)[0],
        "bnb-hybrid": load_bnb(tiny_policy, "hybrid")[0],
        "bnb-nf4": load_bnb(tiny_policy, "nf4")[0],
    }
    for backend, model in loaded.items():
        found = tuple(described(module) for module in parts(model))
        assert found == PRECISION_BY_PART[backend], (backend, dict(zip(PARTS, found, strict=True)))
