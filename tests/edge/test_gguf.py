"""GGUF export and the llama-cpp-python policy: same tokens and answers as transformers."""

import shutil
import subprocess
import sys
import textwrap

import gguf
import numpy as np
import pytest

from litevla.edge.export import MMPROJ_FILE, TEXT_FILE, ExportConfig, export_gguf
from litevla.model.prompt import DEFAULT_INSTRUCTION, action_question, generation_prompt
from litevla.runtime import PolicyConfig, gguf_backend, load_policy
from litevla.runtime.gguf_backend import split_prompt

from ..overfit import SCENES, assert_max_actions_hold, rambling_base, scene


@pytest.fixture(scope="module")
def exports(tiny_policy, tmp_path_factory):
    """Export folders by name, made once per module."""
    root = tmp_path_factory.mktemp("gguf")
    made = {}

    def get(quant: str, hybrid: bool = True, mmproj: str = "", embeddings_q8_0: bool = False):
        mmproj = mmproj or ("f32" if quant == "F32" else "f16")
        name = f"{quant}-{'hybrid' if hybrid else 'full'}-{mmproj}-{embeddings_q8_0}"
        if name not in made:
            config = ExportConfig(
                quant=quant, hybrid=hybrid, mmproj_type=mmproj, embeddings_q8_0=embeddings_q8_0
            )
            made[name] = export_gguf(tiny_policy, root / name, config)
        return made[name]

    return get


def tensor_types(path):
    return {t.name: t.tensor_type.name for t in gguf.GGUFReader(path).tensors}


def assert_same_logits(policy, hf):
    """The GGUF ``policy`` gives transformers' next-token logits on every test scene."""
    prompt = generation_prompt(hf.processor, action_question(DEFAULT_INSTRUCTION))
    for name in SCENES:
        image = scene(name, seed=5)
        inputs = hf.processor(text=[prompt], images=[[image]], return_tensors="pt")
        expected = hf.model(**inputs).logits[0, -1].detach().numpy()
        policy.prefill(image, DEFAULT_INSTRUCTION)
        got = policy.logits()[: len(expected)]
        np.testing.assert_allclose(got, expected, atol=2e-3 * np.abs(expected).max())


@pytest.mark.parametrize("frame_position", ["before_question", "after_question"])
def test_prompt_tokens_are_the_transformers_processor_tokens(tiny_policy, exports, frame_position):
    policy = load_policy(PolicyConfig(backend="gguf", checkpoint=exports("F16")))
    hf = load_policy(PolicyConfig(checkpoint=tiny_policy))
    question = action_question(DEFAULT_INSTRUCTION)
    prompt = generation_prompt(hf.processor, question, frame_position)
    expected = hf.processor(text=[prompt], images=[[scene("red")]])["input_ids"][0]
    before, after = (
        policy._tokens(text) for text in split_prompt(DEFAULT_INSTRUCTION, frame_position)
    )
    image_token = hf.model.config.image_token_id
    assert list(expected) == before + [image_token] * policy.manifest["image_seq_len"] + after


def test_f32_export_gives_the_transformers_logits(tiny_policy, exports):
    policy = load_policy(PolicyConfig(backend="gguf", checkpoint=exports("F32")))
    hf = load_policy(PolicyConfig(checkpoint=tiny_policy))
    assert_same_logits(policy, hf)


def test_the_export_carries_the_checkpoints_policy_json(tiny_policy, tmp_path, monkeypatch):
    from litevla.policy_spec import PolicySpec, read_policy_spec, write_policy_spec

    checkpoint = tmp_path / "policy"
    shutil.copytree(tiny_policy, checkpoint)
    question = "{instruction}. What is the next action?"
    spec = PolicySpec(1, 0.5, 0.0, 224, question, "stop_and_wait", "after_question")
    write_policy_spec(checkpoint, spec)
    folder = export_gguf(checkpoint, tmp_path / "gguf", ExportConfig(quant="F16"))
    assert read_policy_spec(folder) == spec
    policy = load_policy(PolicyConfig(backend="gguf", checkpoint=folder))
    asked = []

    def spy(question, frame_position):
        asked.append(frame_position)
        return split_prompt(question, frame_position)

    monkeypatch.setattr(gguf_backend, "split_prompt", spy)
    policy.predict(scene("red"), DEFAULT_INSTRUCTION)
    assert policy.config.max_actions == 1 and asked == ["after_question"]


def test_a_checkpoint_saved_at_a_smaller_image_side_exports_at_that_size(tiny_policy, tmp_path):
    from litevla.model.loading import load_model, set_image_side

    model, processor = load_model(tiny_policy)
    set_image_side(model, processor, 160)
    model.save_pretrained(tmp_path / "160px")
    processor.save_pretrained(tmp_path / "160px")
    folder = export_gguf(tmp_path / "160px", tmp_path / "gguf", ExportConfig(quant="F32"))
    policy = load_policy(PolicyConfig(backend="gguf", checkpoint=folder))
    hf = load_policy(PolicyConfig(checkpoint=tmp_path / "160px"))
    assert policy.manifest["image_side_px"] == 160 and policy.manifest["image_seq_len"] == 25
    assert_same_logits(policy, hf)


@pytest.mark.parametrize("constrained", [True, False])
def test_f16_greedy_answers_match_transformers(tiny_policy, exports, constrained):
    policy = load_policy(
        PolicyConfig(backend="gguf", checkpoint=exports("F16"), constrained=constrained)
    )
    hf = load_policy(PolicyConfig(checkpoint=tiny_policy, constrained=constrained))
    for name in SCENES:
        for seed in (11, 12):
            image = scene(name, seed)
            answer = policy.predict(image, DEFAULT_INSTRUCTION)
            assert answer.text == hf.predict(image, DEFAULT_INSTRUCTION).text == SCENES[name][1]
    assert set(answer.latency_s) == {"preprocess", "vision", "prefill", "decode", "total"}


def test_hybrid_keeps_the_output_tensor_and_full_quantizes_it(exports):
    hybrid, full = exports("Q4_0"), exports("Q4_0", hybrid=False)
    hybrid_types, full_types = tensor_types(hybrid / TEXT_FILE), tensor_types(full / TEXT_FILE)
    assert hybrid_types["output.weight"] == "F32" and full_types["output.weight"] == "Q4_0"
    assert hybrid_types["blk.0.attn_q.weight"] == full_types["blk.0.attn_q.weight"] == "Q4_0"
    assert set(tensor_types(hybrid / MMPROJ_FILE).values()) <= {"F16", "F32"}
    for folder in (hybrid, full):
        policy = load_policy(PolicyConfig(backend="gguf", checkpoint=folder))
        assert policy.predict(scene("green", 3), DEFAULT_INSTRUCTION).parsed


@pytest.mark.parametrize("hybrid", [True, False])
def test_q8_0_embeddings_leave_the_layers_at_the_quant_type(exports, hybrid):
    types = tensor_types(exports("Q4_1", hybrid=hybrid, embeddings_q8_0=True) / TEXT_FILE)
    assert types["token_embd.weight"] == "Q8_0"
    assert types["output.weight"] == ("F32" if hybrid else "Q8_0")
    assert types["blk.0.attn_q.weight"] == types["blk.0.ffn_down.weight"] == "Q4_1"
    assert tensor_types(exports("Q4_1", hybrid=False) / TEXT_FILE)["token_embd.weight"] == "Q4_1"


@pytest.mark.parametrize(("mmproj", "stored"), [("q8_0", "Q8_0"), ("bf16", "BF16")])
def test_an_8_bit_or_bf16_vision_tower_answers_as_the_f16_one(exports, mmproj, stored):
    other, f16 = exports("Q4_0", mmproj=mmproj), exports("Q4_0")
    assert tensor_types(other / MMPROJ_FILE)["v.blk.0.attn_q.weight"] == stored
    policies = [load_policy(PolicyConfig(backend="gguf", checkpoint=f)) for f in (other, f16)]
    for name in SCENES:
        for seed in (11, 12):
            image = scene(name, seed)
            assert len({p.predict(image, DEFAULT_INSTRUCTION).text for p in policies}) == 1


def test_max_actions_reaches_the_grammar(tmp_path):
    folder = export_gguf(
        rambling_base(tmp_path / "base"),
        tmp_path / "gguf",
        ExportConfig(quant="F32", mmproj_type="f32"),
    )
    config = PolicyConfig(backend="gguf", checkpoint=folder)
    assert_max_actions_hold(config)


@pytest.mark.parametrize("quant", ["Q4_1", "Q8_0", "IQ4_NL", "Q4_K_M"])
def test_other_quant_types_load_and_answer(exports, quant):
    policy = load_policy(PolicyConfig(backend="gguf", checkpoint=exports(quant)))
    for name in SCENES:
        prediction = policy.predict(scene(name, 4), DEFAULT_INSTRUCTION)
        assert prediction.parsed, prediction


def test_the_edge_runtime_runs_without_torch(exports):
    script = textwrap.dedent(
        f"""
        import sys
        BLOCKED = ("torch", "transformers", "peft", "pandas", "matplotlib", "bitsandbytes", "yaml")

        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in BLOCKED:
                    raise ImportError(f"edge runtime imported {{name}}")

        sys.meta_path.insert(0, Block())
        import numpy as np
        from litevla.runtime import PolicyConfig, load_policy

        policy = load_policy(PolicyConfig(backend="gguf", checkpoint={str(exports("F16"))!r}))
        frame = np.zeros((224, 224, 3), dtype=np.uint8)
        print(policy.predict(frame, {DEFAULT_INSTRUCTION!r}).parsed)
        """
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "True"
    assert "Exception ignored" not in result.stderr, "a policy alive at exit ends cleanly"


def test_bad_inputs_are_named(exports, tmp_path):
    with pytest.raises(FileNotFoundError, match="export-gguf"):
        load_policy(PolicyConfig(backend="gguf", checkpoint=tmp_path))
    policy = load_policy(PolicyConfig(backend="gguf", checkpoint=exports("F16")))
    with pytest.raises(ValueError, match="HxWx3 uint8"):
        policy.predict(np.zeros((224, 224), dtype=np.uint8), DEFAULT_INSTRUCTION)
    with pytest.raises(ValueError, match="quant must be one of Q4_0"):
        ExportConfig(quant="Q3_K")
