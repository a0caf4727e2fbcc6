"""Greedy decoding restricted to the action language, for the transformers backends.

The language is finite (:func:`~litevla.actions.action_language`), so every answer the model
may give (separator, action, ``<end_of_utterance>``) is tokenised once into a trie of token
ids. Decoding picks the best allowed token at each branch; where the trie has a single way on
(``_`` after a verb, ``s<end_of_utterance>`` after a duration), those tokens are appended
without asking the model, and fed back together in one forward pass.

llama.cpp gets the same language as GBNF (:func:`~litevla.actions.action_grammar_gbnf`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import numpy as np

from litevla.actions import DEFAULT_LIMITS, SafetyLimits, action_language
from litevla.model.prompt import answer_text

Trie = dict[int, "Trie"]
StepFn = Callable[[list[int]], np.ndarray]
"""Feeds tokens to the model (extending its cache) and returns the last position's logits."""


class TokenTrie:
    """Token-id sequences of every allowed answer; a node with no children is the end."""

    def __init__(self, sequences: Iterable[Sequence[int]]) -> None:
        self.root: Trie = {}
        ends: set[int] = set()
        for sequence in sequences:
            node = self.root
            for token in sequence:
                if id(node) in ends:
                    raise ValueError(f"another answer is a prefix of {list(sequence)}")
                node = node.setdefault(int(token), {})
            if node:
                raise ValueError(f"answer {list(sequence)} is a prefix of another answer")
            ends.add(id(node))

    @classmethod
    def for_actions(
        cls, encode: Callable[[list[str]], list[list[int]]], limits: SafetyLimits = DEFAULT_LIMITS
    ) -> TokenTrie:
        """The trie of ``answer_text(action)`` for every action, tokenised by ``encode``."""
        return cls(encode([answer_text(action) for action in action_language(limits)]))


def greedy_decode(
    first_logits: np.ndarray,
    step: StepFn,
    trie: TokenTrie | None,
    eos_id: int,
    max_new_tokens: int,
) -> tuple[list[int], int]:
    """Greedy answer token ids and the number of model forward passes after the prefill.

    With ``trie`` the answer is always a complete allowed one; without it (to measure how
    often the raw model fails to parse) decoding stops at ``eos_id`` or ``max_new_tokens``.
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
    node = trie.root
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
        if node:
            logits, passes = step(chunk), passes + 1
    return tokens, passes
