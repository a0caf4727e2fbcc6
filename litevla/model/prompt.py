"""The one prompt template, shared by training, every inference backend and the GGUF handler.

Conversations use SmolVLM's chat format::

    <|im_start|>User:<image>{question}<end_of_utterance>
    Assistant: {answer}<end_of_utterance>

or, for a policy trained with the frame after the question (:data:`FramePosition`)::

    <|im_start|>User: {question}<image><end_of_utterance>

The generation prompt ends at ``Assistant:``; the template puts the space before the answer,
so the model is trained to generate ``" " + answer + "<end_of_utterance>"``.
"""

from __future__ import annotations

from typing import Any, Literal

DEFAULT_INSTRUCTION = "drive to the red cylinder"
"""The default task: the simulator's arenas seek the red cylinder, as the paper's robot has one
task (``litevla-infer``'s ``instruction`` parameter changes it on a robot)."""
END_OF_UTTERANCE = "<end_of_utterance>"
ANSWER_SEPARATOR = " "
"""What SmolVLM's template puts between ``Assistant:`` and the answer."""

FramePosition = Literal["before_question", "after_question"]
"""Where the camera frame sits in the user turn. SmolVLM's examples put it first, where under
causal attention none of its tokens sees the instruction; after the question, every image
token attends to the named target, so what the model makes of the frame can depend on it."""


SMOLVLM_CHAT_TEMPLATE = (
    "<|im_start|>{% for message in messages %}{{message['role'] | capitalize}}"
    "{% if message['content'][0]['type'] == 'image' %}{{':'}}{% else %}{{': '}}{% endif %}"
    "{% for line in message['content'] %}{% if line['type'] == 'text' %}{{line['text']}}"
    "{% elif line['type'] == 'image' %}{{ '<image>' }}{% endif %}{% endfor %}"
    "<end_of_utterance>\n{% endfor %}{% if add_generation_prompt %}{{ 'Assistant:' }}{% endif %}"
)
"""SmolVLM-Instruct's chat template, given to the tiny checkpoint the project builds itself."""


def action_question(instruction: str) -> str:
    """The question that asks the policy for its next action."""
    return f"{instruction.rstrip('.')}. What is the next action?"


def user_message(
    question: str, frame_position: FramePosition = "before_question"
) -> dict[str, Any]:
    """The user turn: the camera frame and the question, in the order ``frame_position`` says."""
    image, text = {"type": "image"}, {"type": "text", "text": question}
    content = {"before_question": [image, text], "after_question": [text, image]}
    return {"role": "user", "content": content[frame_position]}


def generation_prompt(
    processor: Any, question: str, frame_position: FramePosition = "before_question"
) -> str:
    """Prompt text up to ``Assistant:``; the processor later expands ``<image>`` into tokens."""
    return processor.apply_chat_template(
        [user_message(question, frame_position)], add_generation_prompt=True
    )


def render_generation_prompt(
    question: str, frame_position: FramePosition = "before_question"
) -> str:
    """What :func:`generation_prompt` renders, without a processor (for the edge runtime)."""
    turns = {"before_question": f":<image>{question}", "after_question": f": {question}<image>"}
    turn = turns[frame_position]
    return f"<|im_start|>User{turn}{END_OF_UTTERANCE}\nAssistant:"


def answer_text(answer: str) -> str:
    """What the model learns to generate after the prompt; the loss covers all of it."""
    return f"{ANSWER_SEPARATOR}{answer}{END_OF_UTTERANCE}"


def strip_answer(generated: str) -> str:
    """The answer inside decoded generated text, without separator and end-of-utterance.

    Only the exact separator and terminator are removed, so any other stray whitespace
    reaches the strict action parser and fails there.
    """
    return generated.split(END_OF_UTTERANCE, 1)[0].removeprefix(ANSWER_SEPARATOR)
