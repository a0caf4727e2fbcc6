"""Constrained greedy decoding over the action trie: always a valid plan, forced runs batched."""

import numpy as np
import pytest

from litevla.actions import MAX_PLAN_ACTIONS, SafetyLimits, action_language, parse_plan
from litevla.model.prompt import END_OF_UTTERANCE, strip_answer
from litevla.runtime.constrained import TokenTrie, greedy_decode

VOCAB = [END_OF_UTTERANCE, *sorted(set("".join(action_language())) | {" "}), "x"]
EOS = 0


def encode(texts):
    """Character tokens."""
    return [[VOCAB.index(c) for c in text] for text in texts]


def decode(tokens):
    return "".join(VOCAB[t] for t in tokens)


class ScriptedModel:
    """Logits that favour the characters of ``wanted``, and 'x' (never allowed) above all."""

    def __init__(self, wanted: str):
        self.wanted = [VOCAB.index(c) for c in wanted] + [EOS]
        self.position = 0
        self.fed: list[list[int]] = []

    def logits(self) -> np.ndarray:
        scores = np.zeros(len(VOCAB))
        scores[VOCAB.index("x")] = 10.0
        if self.position < len(self.wanted):
            scores[self.wanted[self.position]] = 5.0
        return scores

    def step(self, tokens):
        self.fed.append(tokens)
        self.position += len(tokens)
        return self.logits()


@pytest.fixture(scope="module")
def trie():
    return TokenTrie.for_actions(encode)


@pytest.mark.parametrize("wanted", [" forward_0.2_3.0s", " stop", " turn_right_0.05_0.1s"])
def test_decoding_follows_the_model_where_the_grammar_allows(trie, wanted):
    model = ScriptedModel(wanted)
    tokens, passes = greedy_decode(model.logits(), model.step, trie, EOS, 24)
    assert decode(tokens) == wanted + END_OF_UTTERANCE
    assert passes == len(model.fed) < len(tokens), "forced runs go in one pass"
    assert [t for chunk in model.fed for t in chunk] == tokens[: sum(map(len, model.fed))]


@pytest.mark.parametrize("wanted", [" forward_0.9_3.0s", " forwards", "", " forward_0.2_9.0s"])
def test_an_invalid_preference_still_yields_a_valid_action(trie, wanted):
    model = ScriptedModel(wanted)
    tokens, _ = greedy_decode(model.logits(), model.step, trie, EOS, 24)
    parse_plan(strip_answer(decode(tokens)))


def test_the_trie_holds_exactly_the_language_within_the_limits():
    limits = SafetyLimits(max_linear_mps=0.1, max_angular_radps=0.2, max_duration_s=0.5)
    trie = TokenTrie.for_actions(encode, limits)

    def walk(node, prefix):
        if not node:
            yield decode(prefix)
        for token, child in node.items():
            yield from walk(child, [*prefix, token])

    expected = {" " + text for text in action_language(limits)}
    assert set(walk(trie.root, [])) == expected


def test_unconstrained_decoding_stops_at_eos_or_the_cap():
    model = ScriptedModel(" ok")
    model.wanted = [VOCAB.index("x")] * 3 + [EOS]
    tokens, passes = greedy_decode(model.logits(), model.step, None, EOS, 24)
    assert decode(tokens).count("x") >= 3 and len(tokens) == 24 and passes == 23
    model = ScriptedModel(" stop")
    model.wanted = []  # only 'x' scores; without a trie nothing stops it early
    tokens, _ = greedy_decode(model.logits(), model.step, None, EOS, 5)
    assert decode(tokens) == "xxxxx"


def test_an_answer_that_prefixes_another_is_refused():
    for sequences in ([[1, 2], [1, 2, 3]], [[1, 2, 3], [1, 2]]):
        with pytest.raises(ValueError, match="prefix"):
            TokenTrie(sequences)


@pytest.mark.parametrize(
    ("wanted", "answer"),
    [
        (" turn_left_0.5_1.0s forward_0.2_2.5s", " turn_left_0.5_1.0s forward_0.2_2.5s"),
        (" forward_0.1_0.5s stop", " forward_0.1_0.5s stop"),
        (" stop forward_0.2_1.0s", " stop"),  # stop ends a plan
        (" " + " ".join(["forward_0.1_0.5s"] * 6), " " + " ".join(["forward_0.1_0.5s"] * 4)),
    ],
)
def test_plans_decode_action_by_action_within_the_grammar(trie, wanted, answer):
    model = ScriptedModel(wanted)
    tokens, _ = greedy_decode(model.logits(), model.step, trie, EOS, 24)
    assert decode(tokens) == answer + END_OF_UTTERANCE
    assert len(parse_plan(strip_answer(decode(tokens)))) <= MAX_PLAN_ACTIONS
    assert [t for chunk in model.fed for t in chunk] == tokens[: sum(map(len, model.fed))]


def test_a_tokenizer_that_merges_across_the_space_between_actions_is_refused():
    def merging(texts):
        return [[VOCAB.index(c) for c in text.replace("s f", "x")] for text in texts]

    with pytest.raises(ValueError, match="does not split"):
        TokenTrie.for_actions(merging)


@pytest.mark.parametrize("max_actions", [1, 2])
def test_an_answer_holds_at_most_max_actions(trie, max_actions):
    wanted = " turn_left_0.5_1.0s forward_0.2_2.5s forward_0.1_0.5s"
    model = ScriptedModel(wanted)
    tokens, _ = greedy_decode(model.logits(), model.step, trie, EOS, 24, max_actions)
    kept = " " + " ".join(wanted.split()[:max_actions])
    assert decode(tokens) == kept + END_OF_UTTERANCE
    fed = [t for chunk in model.fed for t in chunk]
    assert fed == tokens[: len(fed)]
    assert len(fed) <= len(tokens) - 2, "neither the last action's final run nor EOS is fed"
    with pytest.raises(ValueError, match="max_actions=0"):
        greedy_decode(model.logits(), model.step, trie, EOS, 24, 0)
