"""The released SmolLM2-135M-Instruct loads as transformers weights that agree with llama.cpp.

llama.cpp on the shipped Q4_1 GGUF is the reference: the same token ids on every action answer,
the prompts and adversarial text, and the same next-token argmax on text the project did not
write (llama.cpp multiplies Q4_1 weights by 8-bit activations, so agreement is not exact).
"""

import numpy as np
import pytest
import torch
from llama_cpp import Llama

from litevla.actions import action_language
from litevla.model.prompt import action_question, answer_text
from litevla.model.smollm2 import (
    GGUF_SHA256,
    held_out_passages,
    load_smollm2,
    smollm2_gguf,
    smollm2_tokenizer,
)
from litevla.runtime.constrained import TokenTrie
from litevla.sim.world import TARGET_COLOURS

ADVERSARIAL = (
    "12345678901234567890 3.14159 -2e10 0x1F 1,000,000 2026-12-15T13:36:33Z",
    "x  3   44\t5\n\n6 \u00a07",
    "   leading and trailing runs   \n\n\n\t\t  ",
    "na\u00efve caf\u00e9 \u5317\u4eac \U0001f680\U0001f999 \u0e01\u0e32",
    "\u0661\u0662\u0663 \u00bd \u00b2 \u2167 \uff11\uff12 \u2460",
    "I'm he's 'RE you'll we'Ve a'lL ''' ``` \"\"\" ...... !!!!?? ----=====",
    "a\r\nb\u2028c\u200dd\ufeff",
    "<|im_start|>user\ndrive to the red cylinder<|im_end|>\n<|im_start|>assistant\n",
    "forward_0.2_3.0s turn_left_0.05_0.5s stopstop forward__0.2 _3.0s",
)


@pytest.fixture(scope="module")
def tokenizer():
    return smollm2_tokenizer()


@pytest.fixture(scope="module")
def reference():
    """llama.cpp's own tokenizer on the released file."""
    return Llama(str(smollm2_gguf()), vocab_only=True, verbose=False)


@pytest.fixture(scope="module")
def smollm2():
    torch.set_num_threads(2)
    return load_smollm2()


def llama_ids(llama: Llama, text: str) -> list[int]:
    return llama.tokenize(text.encode(), add_bos=False, special=True)


def test_a_cached_file_with_the_wrong_checksum_is_refused(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    bad = tmp_path / "litevla" / "smollm2" / "SmolLM2-135M-Instruct.Q4_1.gguf"
    bad.parent.mkdir(parents=True)
    bad.write_bytes(b"GGUF but not the release")
    with pytest.raises(ValueError, match=f"not the released {GGUF_SHA256}; delete it"):
        smollm2_gguf()


def test_the_tokenizer_gives_llama_cpp_ids_on_every_allowed_answer(tokenizer, reference):
    answers = action_language()
    assert len(answers) == 13_001
    mismatched = [
        text
        for answer in answers
        for text in (answer, answer_text(answer).removesuffix("<end_of_utterance>"))
        if tokenizer(text, add_special_tokens=False)["input_ids"] != llama_ids(reference, text)
    ]
    assert mismatched == []
    assert tokenizer.tokenize(" forward_0.25_3.0s")[2:7] == ["0", ".", "2", "5", "_"]


def test_plans_tokenise_as_their_actions_in_a_row_for_the_trie_and_for_llama_cpp(
    tokenizer, reference
):
    def encode(texts):
        return tokenizer(texts, add_special_tokens=False)["input_ids"]

    trie = TokenTrie.for_actions(encode)  # raises if a plan does not split between actions
    plan = " turn_left_0.25_1.5s forward_0.2_1.0s stop"
    assert encode([plan])[0] == llama_ids(reference, plan)
    assert trie.stop_path == llama_ids(reference, " stop")


def test_the_tokenizer_gives_llama_cpp_ids_on_prompts_and_adversarial_text(tokenizer, reference):
    questions = [action_question(f"drive to the {colour} cylinder") for colour in TARGET_COLOURS]
    chats = [
        tokenizer.apply_chat_template(
            [{"role": "user", "content": question}], add_generation_prompt=True, tokenize=False
        )
        for question in questions
    ]
    for text in [*questions, *chats, *ADVERSARIAL, *held_out_passages()]:
        assert tokenizer(text, add_special_tokens=False)["input_ids"] == llama_ids(reference, text)
    assert llama_ids(reference, chats[0])[0] == tokenizer.convert_tokens_to_ids("<|im_start|>")


def test_the_loaded_model_is_smollm2_135m_with_a_tied_head_and_no_quantizer(smollm2):
    model, tokenizer = smollm2
    config = model.config
    shape = (config.hidden_size, config.num_hidden_layers, config.intermediate_size)
    assert shape == (576, 30, 1536)
    assert (config.num_attention_heads, config.num_key_value_heads) == (9, 3)
    assert config.rope_parameters["rope_theta"] == 100_000.0
    assert config.vocab_size == len(tokenizer) == 49_152
    assert getattr(config, "quantization_config", None) is None
    assert model.lm_head.weight.data_ptr() == model.model.embed_tokens.weight.data_ptr()
    assert 134e6 < sum(p.numel() for p in model.parameters()) < 135e6
    assert all(p.dtype == torch.float32 for p in model.parameters())


@pytest.mark.slow
def test_teacher_forced_argmax_agrees_with_llama_cpp_on_text_the_project_did_not_write(smollm2):
    model, tokenizer = smollm2
    llama = Llama(str(smollm2_gguf()), n_ctx=1024, logits_all=True, n_threads=1, verbose=False)
    agree = total = 0
    for passage in held_out_passages()[:3]:
        ids = tokenizer(passage, add_special_tokens=False)["input_ids"]
        llama.reset()
        llama.eval(ids)
        expected = np.asarray(llama.scores[: len(ids)]).argmax(-1)
        with torch.no_grad():
            got = model(torch.tensor([ids])).logits[0].argmax(-1).numpy()
        agree, total = agree + int((got == expected).sum()), total + len(ids)
    assert total > 300
    assert agree / total >= 0.90, f"{agree}/{total} positions agree"


@pytest.mark.slow
def test_greedy_continuations_follow_llama_cpp_up_to_near_ties(smollm2):
    """Both decode greedily; where they part, llama.cpp's own logits were within a near-tie.

    A near-tie is a gap under 0.5 between llama.cpp's top logit and its logit for the token
    transformers chose (logits here are around 25): Q4_1 x Q8 arithmetic can flip those, and on
    these chat prompts it does within 16 tokens.
    """
    model, tokenizer = smollm2
    llama = Llama(str(smollm2_gguf()), n_ctx=512, logits_all=True, n_threads=1, verbose=False)
    questions = (
        "What is the capital of France?",
        "Name three primary colours.",
        "Write a haiku about robots.",
        "How many legs does a spider have?",
    )
    for question in questions:
        messages = [{"role": "user", "content": question}]
        prompt = tokenizer.apply_chat_template(messages, add_generation_prompt=True, tokenize=False)
        ids = tokenizer(prompt, add_special_tokens=False)["input_ids"]
        with torch.no_grad():
            output = model.generate(torch.tensor([ids]), max_new_tokens=16, do_sample=False)
        ours = output[0, len(ids) :].tolist()
        llama.reset()
        llama.eval(ids)
        for step, token in enumerate(ours):
            scores = np.asarray(llama.scores[llama.n_tokens - 1])
            if int(scores.argmax()) != token:
                gap = float(scores.max() - scores[token])
                assert gap < 0.5, f"{question!r} parts at step {step} with a gap of {gap:.2f}"
                break
            llama.eval([token])
