"""GGUF export of SmolVLM-256M on SmolLM2: llama.cpp's own smollm pre-tokenizer, same tokens,
logits and answers as transformers (pretrained language model, random vision tower)."""

import gguf
import numpy as np
import pytest

from litevla.actions import action_language
from litevla.edge.export import TEXT_FILE, ExportConfig, export_gguf
from litevla.model.prompt import action_question, answer_text, generation_prompt
from litevla.runtime import PolicyConfig, load_policy
from litevla.runtime.gguf_backend import split_prompt

pytestmark = pytest.mark.slow
INSTRUCTIONS = ("drive to the red cylinder", "drive to the yellow cylinder")


def frame(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (512, 512, 3), dtype=np.uint8)


@pytest.fixture(scope="module")
def exports(smolvlm_smollm2, tmp_path_factory):
    root = tmp_path_factory.mktemp("gguf_smollm2")
    made = {}

    def get(quant: str, **fields):
        name = f"{quant}-{sorted(fields.items())}"
        if name not in made:
            mmproj = "f32" if quant == "F32" else "f16"
            config = ExportConfig(quant=quant, mmproj_type=mmproj, **fields)
            made[name] = export_gguf(smolvlm_smollm2, root / str(len(made)), config)
        return made[name]

    return get


def test_the_converter_names_the_smollm_pre_tokenizer_itself(exports):
    reader = gguf.GGUFReader(exports("F16") / TEXT_FILE)
    assert reader.fields["tokenizer.ggml.pre"].contents() == "smollm"
    assert len(reader.fields["tokenizer.ggml.tokens"].contents()) == 49_280


def test_prompt_and_answer_tokens_are_the_transformers_tokens(smolvlm_smollm2, exports):
    policy = load_policy(PolicyConfig(backend="gguf", checkpoint=exports("F16")))
    hf = load_policy(PolicyConfig(checkpoint=smolvlm_smollm2))
    image_token = hf.model.config.image_token_id
    for instruction in INSTRUCTIONS:
        prompt = generation_prompt(hf.processor, action_question(instruction))
        expected = hf.processor(text=[prompt], images=[[frame(0)]])["input_ids"][0]
        before, after = (policy._tokens(text) for text in split_prompt(instruction))
        assert list(expected) == before + [image_token] * policy.manifest["image_seq_len"] + after
    tokenizer = hf.processor.tokenizer
    mismatched = [
        answer
        for answer in action_language()
        if policy._tokens(answer_text(answer))
        != tokenizer(answer_text(answer), add_special_tokens=False)["input_ids"]
    ]
    assert mismatched == []


def test_f32_export_gives_the_transformers_logits(smolvlm_smollm2, exports):
    policy = load_policy(PolicyConfig(backend="gguf", checkpoint=exports("F32")))
    hf = load_policy(PolicyConfig(checkpoint=smolvlm_smollm2))
    for seed, instruction in enumerate(INSTRUCTIONS):
        prompt = generation_prompt(hf.processor, action_question(instruction))
        inputs = hf.processor(text=[prompt], images=[[frame(seed)]], return_tensors="pt")
        expected = hf.model(**inputs).logits[0, -1].detach().numpy()
        policy.prefill(frame(seed), instruction)
        got = policy.logits()[: len(expected)]
        np.testing.assert_allclose(got, expected, atol=2e-3 * np.abs(expected).max())


def test_f32_greedy_answers_match_transformers_with_and_without_the_grammar(
    smolvlm_smollm2, exports
):
    """Both backends decode with one decoder (the action trie, or plain greedy to
    ``<end_of_utterance>``), so on the F32 export the answers are transformers' answers, free
    text of the untrained model included."""
    for constrained in (False, True):
        config = PolicyConfig(backend="gguf", checkpoint=exports("F32"), constrained=constrained)
        f32 = load_policy(config)
        hf = load_policy(PolicyConfig(checkpoint=smolvlm_smollm2, constrained=constrained))
        for seed, instruction in enumerate(INSTRUCTIONS):
            text = f32.predict(frame(seed), instruction).text
            assert text == hf.predict(frame(seed), instruction).text, (constrained, seed)


def test_the_released_layout_holds_the_wheels_weights_byte_for_byte(exports):
    """The released file is Q4_1 layers and a Q8_0 embedding; its dequantized weights written
    back in that layout are its own bytes, the embedding grown by SmolVLM's added rows."""
    from litevla.model.smollm2 import smollm2_gguf

    released = {t.name: t for t in gguf.GGUFReader(smollm2_gguf()).tensors}
    folder = exports("Q4_1", hybrid=False, embeddings_q8_0=True)
    exported = {t.name: t for t in gguf.GGUFReader(folder / TEXT_FILE).tensors}
    for name, tensor in released.items():
        ours = exported[name]
        assert ours.tensor_type == tensor.tensor_type, name
        theirs = np.asarray(tensor.data).view(np.uint8)
        mine = np.asarray(ours.data).view(np.uint8)[: len(theirs)]
        np.testing.assert_array_equal(mine, theirs, err_msg=name)
    assert exported["output.weight"].tensor_type.name == "Q8_0"
