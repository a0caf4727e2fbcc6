"""SmolVLM-256M on SmolLM2: SmolVLM's token layout, SmolLM2's language model, plain transformers."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from litevla.cli import main as cli_main
from litevla.model.prompt import action_question, generation_prompt, render_generation_prompt
from litevla.model.smollm2 import WEIGHTS_NOTE, load_smollm2
from litevla.model.smolvlm import CARD_FILE, LABEL

SMOLVLM_IDS = {
    "<|endoftext|>": 0,
    "<|im_start|>": 1,
    "<|im_end|>": 2,
    "<global-img>": 49152,
    "<row_1_col_1>": 49153,
    "<row_6_col_6>": 49188,
    "<fake_token_around_image>": 49189,
    "<image>": 49190,
    "<|reserved_special_token_87|>": 49278,
    "<end_of_utterance>": 49279,
}
"""Ids of HuggingFaceTB/SmolVLM-256M-Instruct's tokenizer."""


@pytest.fixture(scope="module")
def smolvlm_dir(smolvlm_smollm2):
    return smolvlm_smollm2


def test_init_arch_takes_the_language_model_by_name(tmp_path, monkeypatch, capsys):
    import litevla.model.smolvlm as smolvlm

    monkeypatch.setattr(smolvlm, "init_smolvlm_256m_smollm2", lambda out: out)
    arguments = ["smolvlm-256m", "--text", "smollm2-135m-instruct", "--out", str(tmp_path)]
    cli_main(["model", "init-arch", *arguments])
    assert (
        f"pretrained language model, random vision tower: {WEIGHTS_NOTE}" in capsys.readouterr().out
    )
    with pytest.raises(SystemExit):
        cli_main(["model", "init-arch", "smolvlm-256m", "--text", "gpt-2", "--out", str(tmp_path)])


@pytest.mark.slow
def test_it_loads_offline_with_plain_transformers_in_smolvlm_layout(smolvlm_dir):
    code = f"""
import json
from transformers import AutoProcessor, Idefics3ForConditionalGeneration
processor = AutoProcessor.from_pretrained({str(smolvlm_dir)!r})
model = Idefics3ForConditionalGeneration.from_pretrained({str(smolvlm_dir)!r})
tokenizer = processor.tokenizer
print(json.dumps({{
    "ids": {{t: tokenizer.convert_tokens_to_ids(t) for t in {list(SMOLVLM_IDS)!r}}},
    "tokens": len(tokenizer), "vocab": model.config.text_config.vocab_size,
    "image_token_id": model.config.image_token_id, "image_seq_len": processor.image_seq_len,
    "special": [tokenizer.bos_token, tokenizer.eos_token, tokenizer.pad_token],
}}))
"""
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "TRANSFORMERS_OFFLINE": "1"}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert result.returncode == 0, result.stderr[-2000:]
    loaded = json.loads(result.stdout.strip().splitlines()[-1])
    assert loaded["ids"] == SMOLVLM_IDS
    assert loaded["tokens"] == loaded["vocab"] == 49_280
    assert loaded["image_token_id"] == SMOLVLM_IDS["<image>"]
    assert loaded["image_seq_len"] == 64
    assert loaded["special"] == ["<|im_start|>", "<end_of_utterance>", "<|im_end|>"]
    card = json.loads((smolvlm_dir / CARD_FILE).read_text())
    assert card["label"] == LABEL == "pretrained language model, random vision tower"
    assert card["language_model"] == WEIGHTS_NOTE


@pytest.mark.slow
def test_its_language_model_is_smollm2_and_its_prompt_is_smolvlms(smolvlm_dir):
    from litevla.model.loading import load_model

    model, processor = load_model(smolvlm_dir)
    smollm2, tokenizer = load_smollm2()
    assert model.lm_head.weight.data_ptr() != model.model.text_model.embed_tokens.weight.data_ptr()
    torch.testing.assert_close(model.lm_head.weight[:49_152], smollm2.lm_head.weight)
    text = "The capital of France is Paris, and the capital of Italy is"
    ids = tokenizer(text, add_special_tokens=False)["input_ids"]
    assert processor.tokenizer(text, add_special_tokens=False)["input_ids"] == ids
    with torch.no_grad():
        expected = smollm2(torch.tensor([ids])).logits[0]
        got = model(input_ids=torch.tensor([ids])).logits[0, :, :49_152]
    torch.testing.assert_close(got, expected, atol=1e-3, rtol=1e-4)

    question = action_question("drive to the blue cylinder")
    prompt = generation_prompt(processor, question)
    assert prompt == render_generation_prompt(question)
    frame = np.zeros((512, 512, 3), dtype=np.uint8)
    inputs = processor(text=[prompt], images=[[frame]], return_tensors="pt")
    ids = inputs["input_ids"][0].tolist()
    assert ids.count(SMOLVLM_IDS["<image>"]) == 64
    start = ids.index(SMOLVLM_IDS["<fake_token_around_image>"])
    assert ids[start + 1] == SMOLVLM_IDS["<global-img>"]
    assert ids[start + 66] == SMOLVLM_IDS["<fake_token_around_image>"]
    assert ids[0] == SMOLVLM_IDS["<|im_start|>"]
    with torch.no_grad():
        output = model.generate(**inputs, max_new_tokens=2, do_sample=False)
    assert output.shape[1] == len(ids) + 2


@pytest.mark.slow
def test_the_sim_policy_base_is_smollm2_behind_the_tiny_bases_tower(tmp_path):
    from transformers import Idefics3ForConditionalGeneration

    from litevla.model.loading import load_model
    from litevla.model.smolvlm import SIM_LABEL, init_smollm2_sim
    from litevla.training.tiny_base import init_tiny

    tiny = init_tiny(tmp_path / "tiny")
    frame = np.zeros((224, 224, 3), dtype=np.uint8)
    base = init_smollm2_sim(tmp_path / "base", tiny, [frame, np.full_like(frame, 200)])
    model, processor = load_model(base)
    tower = Idefics3ForConditionalGeneration.from_pretrained(tiny).model.vision_model
    for name, weight in tower.state_dict().items():
        torch.testing.assert_close(model.model.vision_model.state_dict()[name], weight)
    smollm2, _ = load_smollm2()
    torch.testing.assert_close(model.lm_head.weight[:49_152], smollm2.lm_head.weight)
    assert model.config.text_config.num_hidden_layers == 30
    assert model.model.connector.modality_projection.proj.in_features == 4 * 96

    prompt = generation_prompt(processor, action_question("drive to the yellow cylinder"))
    frame = np.zeros((224, 224, 3), dtype=np.uint8)
    inputs = processor(text=[prompt], images=[[frame]], return_tensors="pt")
    ids = inputs["input_ids"][0].tolist()
    assert ids.count(model.config.image_token_id) == 49 == processor.image_seq_len
    assert model.config.image_token_id == SMOLVLM_IDS["<image>"]
    with torch.no_grad():
        assert model(**inputs).logits.shape == (1, len(ids), 49_280)
    card = json.loads((tmp_path / "base" / CARD_FILE).read_text())
    assert card["label"] == SIM_LABEL and card["language_model"] == WEIGHTS_NOTE
    assert str(tiny) in card["vision_tower"] and "centred on 2 training frames" in card["connector"]


def test_the_centred_connector_tells_a_frame_from_its_mirror_image(tmp_path):
    """A tower whose tokens are almost one common vector (as the caption-pretrained tiny
    tower's are) hides which side a target is on from a random connector; centring shows it."""
    from transformers import AutoProcessor, Idefics3ForConditionalGeneration

    from litevla.model.smolvlm import centre_connector
    from litevla.training.tiny_base import init_tiny

    folder = init_tiny(tmp_path / "tiny")
    model = Idefics3ForConditionalGeneration.from_pretrained(folder).eval()
    processor = AutoProcessor.from_pretrained(folder)
    with torch.no_grad():  # collapse the tower: every patch nearly the same embedding
        patches = model.model.vision_model.embeddings.patch_embedding
        patches.weight *= 0.02
        patches.bias.copy_(torch.linspace(-3.0, 3.0, len(patches.bias)))
    frame = np.full((224, 224, 3), 90, dtype=np.uint8)
    frame[60:160, 20:80] = (200, 30, 30)  # a red cylinder left of centre
    frames = [frame, frame[:, ::-1].copy(), np.full_like(frame, 160)]
    pixels = processor.image_processor([[f] for f in frames], return_tensors="pt")["pixel_values"]

    def image_tokens():
        with torch.no_grad():
            features = model.model.vision_model(pixel_values=pixels[:, 0]).last_hidden_state
            return model.model.connector(features)

    def mirror_difference(tokens):
        return float((tokens[0] - tokens[1]).norm() / tokens[0].norm())

    before = image_tokens()
    shared = centre_connector(model, pixels[:, 0])
    after = image_tokens()
    assert shared > 0.95, "the collapsed tower's tokens share most of their energy"
    assert mirror_difference(before) < 0.01 and mirror_difference(after) > 0.1
    word_norm = model.model.text_model.embed_tokens.weight.norm(dim=1).median()
    torch.testing.assert_close(after.norm(dim=-1).median(), word_norm, rtol=0.05, atol=0)
