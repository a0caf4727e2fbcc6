"""The action language: parsing is strict, formatting round-trips, and the language a decoder
holds (``action_language``) is exactly the set the parser accepts."""

import itertools
import math
import random
import re
import subprocess
import sys

import pytest
from hypothesis import given
from hypothesis import strategies as st

from litevla.actions import (
    DEFAULT_LIMITS,
    MAX_PLAN_ACTIONS,
    STOP,
    VERBS,
    Action,
    ActionParseError,
    LabelThresholds,
    SafetyLimits,
    action_language,
    format_action,
    format_plan,
    label_from_velocity,
    mirrored_plan,
    parse_action,
    parse_plan,
)


def enumerate_valid_strings(limits: SafetyLimits) -> set[str]:
    """Every accepted string, built independently of the parser: verbs x grid numbers."""

    def grid(maximum: float, decimals: int) -> list[str]:
        values = []
        for k in range(1, math.floor(maximum * 10**decimals + 1e-9) + 1):
            text = f"{k / 10**decimals:.{decimals}f}"
            if decimals == 2 and text.endswith("0"):
                text = text[:-1]
            values.append(text)
        return values

    durations = grid(limits.max_duration_s, 1)
    valid = {"stop"}
    for verb, maximum in (
        ("forward", limits.max_linear_mps),
        ("backward", limits.max_linear_mps),
        ("turn_left", limits.max_angular_radps),
        ("turn_right", limits.max_angular_radps),
    ):
        for speed, duration in itertools.product(grid(maximum, 2), durations):
            valid.add(f"{verb}_{speed}_{duration}s")
    return valid


VALID = enumerate_valid_strings(DEFAULT_LIMITS)


def accepts(text: str) -> bool:
    try:
        parse_action(text)
    except ActionParseError:
        return False
    return True


@pytest.mark.parametrize(
    ("text", "linear_x", "angular_z"),
    [
        ("forward_0.2_3.0s", 0.2, 0.0),
        ("turn_left_0.1_2.5s", 0.0, 0.1),
        ("turn_right_0.5_1.0s", 0.0, -0.5),
        ("backward_0.05_1.0s", -0.05, 0.0),
        ("stop", 0.0, 0.0),
    ],
)
def test_paper_examples_parse_with_rep103_signs(text, linear_x, angular_z):
    action = parse_action(text)
    assert action.linear_x == pytest.approx(linear_x)
    assert action.angular_z == pytest.approx(angular_z)
    assert format_action(action) == text


def test_stop_is_bare_and_zero():
    assert parse_action("stop") == STOP
    assert (STOP.speed, STOP.duration_s) == (0.0, 0.0)
    with pytest.raises(ValueError, match="bare"):
        Action("stop", 0.1, 1.0)


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("", "empty"),
        (" ", "whitespace"),
        ("forward_0.2_3.0s ", "whitespace"),
        ("\tforward_0.2_3.0s", "whitespace"),
        ("forward_0.2_3.0s\n", "whitespace"),
        ("forward_0.2\u00a0_3.0s", "whitespace"),
        ("forward_0.2_3.0s\x00", "does not match|trailing"),
        ("\uff46orward_0.2_3.0s", "non-ASCII"),  # fullwidth f
        ("f\u043erward_0.2_3.0s", "non-ASCII"),  # Cyrillic o
        ("forward_\u0660.\u0662_3.0s", "non-ASCII"),  # Arabic-Indic digits
        ("forward_0.2_3.0\u0455", "non-ASCII"),  # Cyrillic dze looks like s
        ("forward_nan_3.0s", "does not match"),
        ("forward_inf_3.0s", "does not match"),
        ("forward_-0.2_3.0s", "does not match"),
        ("forward_1e-1_3.0s", "does not match"),
        ("forward_0.4_1.0s", "exceeds the limit"),
        ("turn_left_1.5_1.0s", "exceeds the limit"),
        ("forward_0.2_9.0s", "exceeds the limit"),
        ("forward_" + "9" * 400 + ".0_1.0s", "must be > 0"),
        ("forward_0.0_1.0s", "must be > 0"),
        ("forward_0.2_0.0s", "must be > 0"),
        ("forward_0.20_3.0s", "not canonical"),
        ("forward_00.2_3.0s", "does not match"),
        ("forward_.2_3.0s", "does not match"),
        ("forward_0.2_3s", "does not match"),
        ("forward_0.2_3.00s", "trailing|does not match"),
        ("forward_0.2_3.0", "does not match"),
        ("forward_0.2_3.0sforward_0.2_3.0s", "trailing"),
        ("forward_0.2_3.0s,turn_left_0.1_1.0s", "trailing"),
        ("stopstop", "trailing"),
        ("stop_0.0_1.0s", "trailing"),
        ("STOP", "does not match"),
        ("Forward_0.2_3.0s", "does not match"),
        ("left_0.2_3.0s", "does not match"),
        ("Assistant:forward_0.2_3.0s", "does not match"),
        ("What action should the robot take?", "whitespace"),
    ],
)
def test_invalid_strings_raise_with_a_reason(text, reason):
    with pytest.raises(ActionParseError, match=reason):
        parse_action(text)


def test_non_strings_raise_parse_error():
    for value in (None, 0.2, b"stop", ["stop"]):
        with pytest.raises(ActionParseError, match="expected a string"):
            parse_action(value)  # type: ignore[arg-type]


actions_within_limits = st.one_of(
    st.just(STOP),
    st.builds(
        Action,
        st.sampled_from(["forward", "backward"]),
        st.integers(1, 30).map(lambda k: k / 100),
        st.integers(1, 50).map(lambda k: k / 10),
    ),
    st.builds(
        Action,
        st.sampled_from(["turn_left", "turn_right"]),
        st.integers(1, 100).map(lambda k: k / 100),
        st.integers(1, 50).map(lambda k: k / 10),
    ),
)


@given(actions_within_limits)
def test_format_then_parse_is_identity(action):
    assert parse_action(format_action(action)) == action


@given(actions_within_limits)
def test_mirroring_negates_yaw_only_and_is_an_involution(action):
    mirrored = action.mirrored()
    assert mirrored.angular_z == -action.angular_z
    assert mirrored.linear_x == action.linear_x
    assert mirrored.mirrored() == action


near_miss = st.from_regex(
    re.compile(r"(stop|forward|backward|turn_left|turn_right|\w{0,4})(_[-+0-9.e]{0,6}){0,3}s?.?"),
    fullmatch=True,
)


@given(st.one_of(st.text(max_size=40), near_miss))
def test_any_text_either_raises_or_is_a_canonical_valid_action(text):
    try:
        action = parse_action(text)
    except ActionParseError:
        assert text not in VALID
        return
    assert text in VALID
    assert format_action(action) == text


def mutate(text: str, rng: random.Random, alphabet: str) -> str:
    chars = list(text)
    for _ in range(rng.randint(1, 3)):
        operation = rng.choice(("insert", "delete", "replace", "swap"))
        position = rng.randrange(len(chars) + 1)
        if operation == "insert" or not chars:
            chars.insert(position, rng.choice(alphabet))
        elif operation == "delete":
            del chars[min(position, len(chars) - 1)]
        elif operation == "replace":
            chars[min(position, len(chars) - 1)] = rng.choice(alphabet)
        else:
            i, j = rng.randrange(len(chars)), rng.randrange(len(chars))
            chars[i], chars[j] = chars[j], chars[i]
    return "".join(chars)


def test_fuzz_100k_random_and_mutated_strings_agree_with_the_enumerated_language():
    rng = random.Random(20261213)
    alphabet = "forwadbckturn_lighsp0123456789.-+e s\n\t\u00a0\u043e\uff10\u0660"
    valid = sorted(VALID)
    accepted_invalid, rejected_valid, accepted = [], [], 0
    for i in range(100_000):
        if i % 2:
            text = mutate(rng.choice(valid), rng, alphabet)
        else:
            text = "".join(rng.choice(alphabet) for _ in range(rng.randint(0, 24)))
        ok = accepts(text)
        accepted += ok
        if ok and text not in VALID:
            accepted_invalid.append(text)
        if not ok and text in VALID:
            rejected_valid.append(text)
    assert accepted_invalid == []
    assert rejected_valid == []
    assert accepted > 100, "the mutations should sometimes land on valid actions"


@pytest.mark.parametrize(
    "limits", [DEFAULT_LIMITS, SafetyLimits(max_linear_mps=0.26, max_angular_radps=1.9)]
)
def test_the_decoder_language_is_exactly_the_parser_language(limits):
    language = action_language(limits)
    assert len(language) == len(set(language))
    assert set(language) == enumerate_valid_strings(limits)
    beyond = enumerate_valid_strings(SafetyLimits(1.0, 2.0, 9.0)) - set(language)
    assert beyond
    for text in sorted(beyond)[::97]:
        with pytest.raises(ActionParseError):
            parse_action(text, limits)


@pytest.mark.parametrize(
    "text",
    [
        "forward_0.2_3.0s",
        "turn_left_0.5_1.0s forward_0.2_2.5s",
        "turn_right_0.25_0.5s forward_0.3_5.0s turn_left_1.0_0.5s stop",
        "forward_0.1_1.0s stop",
        "stop",
    ],
)
def test_plans_round_trip_and_mirror(text):
    plan = parse_plan(text)
    assert format_plan(plan) == text
    assert mirrored_plan(mirrored_plan(plan)) == plan
    assert format_plan(mirrored_plan(plan)).count("turn_left") == text.count("turn_right")


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("stop forward_0.2_1.0s", "'stop' ends a plan"),
        ("forward_0.2_1.0s  forward_0.2_1.0s", "action 2 of 3: invalid action '': empty"),
        (" forward_0.2_1.0s", "action 1 of 2"),
        ("forward_0.2_1.0s ", "action 2 of 2"),
        (" ".join(["forward_0.2_1.0s"] * (MAX_PLAN_ACTIONS + 1)), "at most 4"),
        ("forward_0.2_1.0s forward_0.4_1.0s", "action 2 of 2: 'forward_0.4_1.0s': speed 0.4"),
        ("forward_0.2_1.0s\tstop", "whitespace"),
    ],
)
def test_invalid_plans_raise_naming_the_action(text, reason):
    with pytest.raises(ActionParseError, match=re.escape(reason)):
        parse_plan(text)


@pytest.mark.parametrize(
    ("linear", "angular", "duration", "expected"),
    [
        (0.21, 0.01, 2.7, "forward_0.2_2.5s"),
        (-0.1, 0.0, 1.0, "backward_0.1_1.0s"),
        (0.0, 0.5, 1.2, "turn_left_0.5_1.0s"),
        (0.05, -0.26, 0.1, "turn_right_0.25_0.5s"),
        (0.2, 0.3, 1.0, "forward_0.2_1.0s"),  # 0.3 rad/s * 0.5 m < 0.2 m/s: forward dominates
        (0.01, 0.01, 4.0, "stop"),
        (0.2, 0.0, 60.0, "forward_0.2_5.0s"),  # duration capped at the limit
    ],
)
def test_label_from_velocity_uses_the_documented_thresholds(linear, angular, duration, expected):
    assert format_action(label_from_velocity(linear, angular, duration)) == expected


def test_label_from_velocity_rejects_out_of_limit_and_non_finite_commands():
    with pytest.raises(ValueError, match="beyond the safety limit"):
        label_from_velocity(0.5, 0.0, 1.0)
    with pytest.raises(ValueError, match="finite"):
        label_from_velocity(float("nan"), 0.0, 1.0)
    coarse = LabelThresholds(speed_step=0.1)
    assert format_action(label_from_velocity(0.16, 0.0, 1.0, thresholds=coarse)) == (
        "forward_0.2_1.0s"
    )


@pytest.mark.parametrize(
    ("linear", "angular"),
    [(0.32, 0.0), (-0.31, 0.0), (0.0, 1.02), (0.0, -1.1), (0.35, 0.9)],
)
def test_label_from_velocity_rejects_a_command_beyond_the_limits_before_rounding(linear, angular):
    # 0.32 m/s would round to forward_0.3, inside the limit; (0.35, 0.9) is a turn whose
    # linear part is beyond it.
    with pytest.raises(ValueError, match="beyond the safety limit"):
        label_from_velocity(linear, angular, 1.0)


def test_label_from_velocity_accepts_commands_at_the_limits():
    assert format_action(label_from_velocity(0.3, 0.0, 1.0)) == "forward_0.3_1.0s"
    assert format_action(label_from_velocity(0.0, -1.0, 1.0)) == "turn_right_1.0_1.0s"


def test_every_label_is_a_parseable_action():
    for linear, angular in itertools.product([-0.3, -0.1, 0.0, 0.03, 0.3], [-1.0, -0.1, 0, 0.7]):
        label = label_from_velocity(linear, angular, 1.3)
        assert parse_action(format_action(label)) == label
        assert label.verb in VERBS


def test_importing_the_core_pulls_in_no_heavy_backend():
    code = (
        "import sys, litevla, litevla.actions; "
        "heavy = {'rclpy', 'llama_cpp', 'mujoco', 'OpenGL', 'torch'} & set(sys.modules); "
        "print(sorted(heavy))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"
