"""The offline SmolVLM-architecture checkpoints load with plain transformers and fit together."""

import numpy as np
import pytest
import torch
from transformers import AutoProcessor, Idefics3Config, Idefics3ForConditionalGeneration

from litevla.model.build import SMOLVLM_256M, SMOLVLM_256M_VOCAB, TINY, ArchSpec, idefics3_config
from litevla.model.prompt import (
    DEFAULT_INSTRUCTION,
    action_question,
    answer_text,
    generation_prompt,
    render_generation_prompt,
    strip_answer,
)
from litevla.training.tiny_base import init_tiny


@pytest.fixture(scope="module")
def tiny_dir(tmp_path_factory):
    return init_tiny(tmp_path_factory.mktemp("tiny"))


def test_tiny_checkpoint_loads_offline_and_generates(tiny_dir):
    processor = AutoProcessor.from_pretrained(tiny_dir)
    model = Idefics3ForConditionalGeneration.from_pretrained(tiny_dir)
    config = model.config
    assert config.image_token_id == processor.tokenizer.convert_tokens_to_ids("<image>")
    assert config.text_config.architectures == ["VLlama3ForCausalLM"]
    assert not config.tie_word_embeddings
    assert model.lm_head.weight.data_ptr() != model.model.text_model.embed_tokens.weight.data_ptr()
    assert config.text_config.vocab_size % 64 == 0
    assert config.text_config.vocab_size >= len(processor.tokenizer)
    frame = np.zeros((224, 224, 3), dtype=np.uint8)
    prompt = generation_prompt(processor, action_question(DEFAULT_INSTRUCTION))
    inputs = processor(text=[prompt], images=[[frame]], return_tensors="pt")
    image_tokens = int((inputs["input_ids"] == config.image_token_id).sum())
    assert image_tokens == TINY.image_seq_len == processor.image_seq_len == 49
    assert inputs["pixel_values"].shape[-2:] == (224, 224)
    output = model.generate(**inputs, max_new_tokens=3, do_sample=False)
    assert output.shape[1] == inputs["input_ids"].shape[1] + 3


def test_prompt_and_answer_tokenise_as_the_chat_template_renders_them(tiny_dir):
    processor = AutoProcessor.from_pretrained(tiny_dir)
    tokenizer = processor.tokenizer
    question = action_question("drive to the blue cylinder")
    full = processor.apply_chat_template(
        [
            {"role": "user", "content": [{"type": "image"}, {"type": "text", "text": question}]},
            {"role": "assistant", "content": [{"type": "text", "text": "turn_left_0.25_0.5s"}]},
        ]
    )
    prompt = generation_prompt(processor, question)
    assert full == prompt + answer_text("turn_left_0.25_0.5s") + "\n"
    assert render_generation_prompt(question) == prompt
    joint = tokenizer(prompt + answer_text("turn_left_0.25_0.5s"), add_special_tokens=False)
    apart = (
        tokenizer(prompt, add_special_tokens=False)["input_ids"]
        + tokenizer(answer_text("turn_left_0.25_0.5s"), add_special_tokens=False)["input_ids"]
    )
    assert joint["input_ids"] == apart
    assert strip_answer(" stop<end_of_utterance><|im_end|>") == "stop"
    assert strip_answer("  stop<end_of_utterance>") == " stop", "only one separator is removed"


def test_the_frame_after_the_question_renders_as_the_chat_template_does(tiny_dir):
    processor = AutoProcessor.from_pretrained(tiny_dir)
    question = action_question("drive to the blue cylinder")
    prompt = generation_prompt(processor, question, "after_question")
    assert prompt == render_generation_prompt(question, "after_question")
    assert prompt.index(question) < prompt.index("<image>")
    assert prompt != generation_prompt(processor, question)


def test_normalisation_matches_the_data_pipeline(tiny_dir):
    from litevla.data.transforms import normalize
    from litevla.model.build import SIGLIP_MEAN, SIGLIP_STD

    processor = AutoProcessor.from_pretrained(tiny_dir)
    frame = np.random.default_rng(0).integers(0, 256, (224, 224, 3), dtype=np.uint8)
    pixels = processor.image_processor([[frame]], return_tensors="pt")["pixel_values"][0, 0]
    expected = torch.from_numpy(normalize(frame, SIGLIP_MEAN, SIGLIP_STD)).permute(2, 0, 1)
    assert torch.allclose(pixels, expected, atol=2e-2)


def test_smolvlm_256m_architecture_has_the_published_size():
    config = idefics3_config(SMOLVLM_256M, SMOLVLM_256M_VOCAB, image_token_id=4, pad_token_id=2)
    with torch.device("meta"):
        model = Idefics3ForConditionalGeneration(config)
    parameters = sum(p.numel() for p in model.parameters())
    assert 256.0e6 < parameters < 257.0e6
    assert SMOLVLM_256M.image_seq_len == 64
    tied = Idefics3Config(**{**config.to_dict(), "tie_word_embeddings": True})
    with torch.device("meta"):
        tied_model = Idefics3ForConditionalGeneration(tied)
    tied_parameters = sum(p.numel() for p in tied_model.parameters())
    assert 227.0e6 < tied_parameters < 229.0e6, "a tied lm_head would be SmolVLM-228M"


def test_image_sides_that_cannot_be_pixel_shuffled_are_refused():
    spec = ArchSpec(**{**TINY.__dict__, "image_side_px": 224, "scale_factor": 4})
    with pytest.raises(ValueError, match="cannot be pixel-shuffled"):
        _ = spec.image_seq_len


def test_set_image_side_changes_tokens_per_frame_and_refuses_bad_sides(tiny_dir):
    from litevla.model.loading import load_model, set_image_side

    model, processor = load_model(tiny_dir)
    set_image_side(model, processor, 160)
    frame = np.zeros((224, 224, 3), dtype=np.uint8)
    prompt = generation_prompt(processor, action_question(DEFAULT_INSTRUCTION))
    inputs = processor(text=[prompt], images=[[frame]], return_tensors="pt")
    assert inputs["pixel_values"].shape[-2:] == (160, 160)
    assert int((inputs["input_ids"] == model.config.image_token_id).sum()) == 25
    assert model.generate(**inputs, max_new_tokens=2, do_sample=False).shape[1] > 0
    with pytest.raises(ValueError, match="multiple of patch_size"):
        set_image_side(model, processor, 200)


def test_a_set_image_side_is_saved_with_the_tower_reading_the_rows_it_read_before(
    tiny_dir, tmp_path
):
    from litevla.model.loading import load_model, set_image_side

    frame = np.random.default_rng(0).integers(0, 256, (224, 224, 3), dtype=np.uint8)

    def logits(model, processor):
        prompt = generation_prompt(processor, action_question(DEFAULT_INSTRUCTION))
        inputs = processor(text=[prompt], images=[[frame]], return_tensors="pt")
        with torch.no_grad():
            return model(**inputs).logits[0, -1]

    # How the tower reads 160-px frames with its 224-px table: transformers' own bucketing.
    model, processor = load_model(tiny_dir)
    processor.image_processor.size = processor.image_processor.max_image_size = {
        "longest_edge": 160
    }
    processor.image_seq_len = 25
    expected = logits(model, processor)
    model, processor = load_model(tiny_dir)
    set_image_side(model, processor, 160)
    table = model.model.vision_model.embeddings.position_embedding.weight
    assert table.shape[0] == (160 // model.config.vision_config.patch_size) ** 2
    assert torch.equal(logits(model, processor), expected)
    model.save_pretrained(tmp_path)
    processor.save_pretrained(tmp_path)
    model, processor = load_model(tmp_path)  # 160 px is now the checkpoint's own size
    assert model.config.vision_config.image_size == 160
    assert torch.equal(logits(model, processor), expected)
