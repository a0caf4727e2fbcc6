"""Greedy decoding restricted to the plan language, for every backend.

An answer is a separator, one to ``max_actions`` actions separated by single spaces
(:func:`~litevla.actions.parse_plan`) and ``<end_of_utterance>``. Each action is a word of a
finite language (:func:`~litevla.actions.action_language`), tokenised once, with the space
before it, into a trie of token ids. The space is where byte-level pre-tokenizers split, so a
plan's tokens are its actions' tokens in a row (checked when the trie is built) and one trie
serves every position. Decoding picks the best allowed token at each branch; where the trie has
a single way on (``_`` after a verb, ``s`` after a duration), those tokens are appended without
asking the model, and fed back together in one forward pass. After an action the model chooses
between ``<end_of_utterance>`` and a next action, unless the action was ``stop`` or the last
one the answer may have: ``max_actions`` 1 holds a policy trained on single actions to them,
and bounds its decoding to one action's tokens.

A backend supplies the tokenizer and a step function over its own cache: transformers' or
llama.cpp's.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from litevla.actions import (
    DEFAULT_LIMITS,
    MAX_PLAN_ACTIONS,
    PLAN_SEPARATOR,
    SafetyLimits,
    action_language,
    check_max_actions,
)
from litevla.model.prompt import ANSWER_SEPARATOR

Trie = dict[int, "Trie"]
StepFn = Callable[[list[int]], np.ndarray]
"""Feeds tokens to the model (extending its cache) and returns the last position's logits."""
Encode = Callable[[list[str]], list[list[int]]]
"""A tokenizer without special tokens: texts to token ids."""
JOIN_CHECKS = 64
"""Random plans on which the trie checks that a plan tokenises as its actions in a row."""


class TokenTrie:
    """Token-id sequences of every allowed action; a node with no children ends an action."""

    def __init__(self, sequences: Iterable[Sequence[int]], stop: Sequence[int] = ()) -> None:
        self.root: Trie = {}
        ends: set[int] = set()
        for sequence in sequences:
            node = self.root
            for token in sequence:
                if id(node) in ends:
                    raise ValueError(f"another action is a prefix of {list(sequence)}")
                node = node.setdefault(int(token), {})
            if node:
                raise ValueError(f"action {list(sequence)} is a prefix of another action")
            ends.add(id(node))
        self.stop_path = [int(token) for token in stop]
        """The tokens of ``stop``, after which a plan ends."""

    @classmethod
    def for_actions(cls, encode: Encode, limits: SafetyLimits = DEFAULT_LIMITS) -> TokenTrie:
        """The trie of ``" " + action`` for every action within ``limits``, tokenised by
        ``encode``; ValueError if ``encode`` does not split plans between their actions."""
        language = action_language(limits)
        texts = [ANSWER_SEPARATOR + action for action in language]
        sequences = encode(texts)
        check_plans_split_between_actions(
            encode, language, dict(zip(texts, sequences, strict=True))
        )
        return cls(sequences, sequences[language.index("stop")])


def check_plans_split_between_actions(
    encode: Encode, language: list[str], tokens: dict[str, list[int]]
) -> None:
    """Raise ValueError unless random plans tokenise as their actions' tokens in a row."""
    rng = random.Random(0)
    plans = [rng.sample(language[1:], rng.randint(2, MAX_PLAN_ACTIONS)) for _ in range(JOIN_CHECKS)]
    texts = [ANSWER_SEPARATOR + PLAN_SEPARATOR.join(plan) for plan in plans]
    for text, plan, got in zip(texts, plans, encode(texts), strict=True):
        expected = [t for action in plan for t in tokens[ANSWER_SEPARATOR + action]]
        if list(got) != expected:
            raise ValueError(
                f"the tokenizer does not split {text!r} between its actions ({list(got)} != "
                f"{expected}): constrained decoding cannot hold plans for it"
            )


def greedy_decode(
    first_logits: np.ndarray,
    step: StepFn,
    trie: TokenTrie | None,
    eos_id: int,
    max_new_tokens: int,
    max_actions: int = MAX_PLAN_ACTIONS,
) -> tuple[list[int], int]:
    """Greedy answer token ids and the number of model forward passes after the prefill.

    With ``trie`` the answer is always a complete allowed plan of at most ``max_actions``
    actions, ending in ``eos_id``; without
    it (to measure how often the raw model fails to parse) decoding stops at ``eos_id`` or
    ``max_new_tokens``.
    """
    logits, tokens, passes = first_logits, [], 0
    if trie is None:
        while len(tokens) < max_new_tokens:
            token = int(np.argmax(logits))
            tokens.append(token)
            if token == eos_id or len(tokens) == max_new_tokens:
                break
            logits, passes = step([token]), passes + 1
        return tokens, passes
    for actions in range(1, check_max_actions(max_actions) + 1):
        node, action = trie.root, []
        while node:
            allowed = list(node)
            token = allowed[int(np.argmax(logits[allowed]))] if len(allowed) > 1 else allowed[0]
            chunk = [token]
            node = node[token]
            while len(node) == 1:
                (forced,) = node
                chunk.append(forced)
                node = node[forced]
            tokens += chunk
            action += chunk
            if node:
                logits, passes = step(chunk), passes + 1
        if action == trie.stop_path or actions == max_actions:
            break
        logits, passes = step(chunk), passes + 1
        best_next = max(trie.root, key=lambda t: logits[t])
        if logits[eos_id] >= logits[best_next]:
            break
    tokens.append(eos_id)
    return tokens, passes
