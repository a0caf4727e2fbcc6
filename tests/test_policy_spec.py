"""policy.json: a policy's facts travel with its weights, and a setting that contradicts them
is refused by name."""

import json
from dataclasses import asdict
from pathlib import Path

import pytest

from litevla.actions import MAX_PLAN_ACTIONS
from litevla.model.prompt import action_question
from litevla.policy_spec import (
    POLICY_FILE,
    PolicyFileError,
    PolicySpec,
    default_execution,
    read_policy_spec,
    recommended_execution,
    trained_frame_position,
    write_policy_spec,
)
from litevla.runtime.config import PolicyConfig, resolve
from litevla.shipped import SHIPPED

PLAN = PolicySpec(
    plan_actions=2,
    chunk_horizon_s=3.0,
    lookahead_s=0.0,
    image_side_px=224,
    prompt=action_question("{instruction}"),
    execution="latency_aware",
)


@pytest.fixture
def plan_policy(tmp_path: Path) -> Path:
    write_policy_spec(tmp_path, PLAN)
    return tmp_path


def test_it_reads_back_what_was_written(plan_policy):
    assert read_policy_spec(plan_policy) == PLAN


def test_a_field_at_its_default_is_not_written_so_earlier_files_stay_byte_for_byte(tmp_path):
    shipped = SHIPPED / "default" / POLICY_FILE
    write_policy_spec(tmp_path, read_policy_spec(shipped.parent))
    assert (tmp_path / POLICY_FILE).read_bytes() == shipped.read_bytes()
    assert "frame_position" not in json.loads((tmp_path / POLICY_FILE).read_text())


def test_open_settings_take_the_policys_values(plan_policy):
    assert resolve(PolicyConfig(checkpoint=plan_policy)).max_actions == 2
    assert default_execution(plan_policy) == "latency_aware"


def test_a_folder_without_one_keeps_the_grammars_longest_plan_and_the_default_executor(tmp_path):
    assert resolve(PolicyConfig(checkpoint=tmp_path)).max_actions == MAX_PLAN_ACTIONS
    assert resolve(PolicyConfig(checkpoint=tmp_path, max_actions=1)).max_actions == 1
    assert default_execution(tmp_path) == "stop_and_wait"


def test_a_plan_length_or_image_side_that_contradicts_it_is_refused_naming_the_file(plan_policy):
    with pytest.raises(PolicyFileError, match=rf"max_actions=1 contradicts .*{POLICY_FILE}"):
        resolve(PolicyConfig(checkpoint=plan_policy, max_actions=1))
    with pytest.raises(PolicyFileError, match="image_side_px=256 contradicts"):
        resolve(PolicyConfig(checkpoint=plan_policy, image_side_px=256))
    assert resolve(PolicyConfig(checkpoint=plan_policy, max_actions=2, image_side_px=224))


def test_a_policy_trained_with_another_prompt_is_refused(tmp_path):
    write_policy_spec(tmp_path, PolicySpec(**{**asdict(PLAN), "prompt": "{instruction}?"}))
    with pytest.raises(PolicyFileError, match="trained with the prompt"):
        resolve(PolicyConfig(checkpoint=tmp_path))


@pytest.mark.parametrize("text", ["{", '{"plan_actions": 9}', '{"plan_actions": 1}'])
def test_a_broken_file_is_one_error_naming_it(tmp_path, text):
    (tmp_path / POLICY_FILE).write_text(text)
    with pytest.raises(PolicyFileError, match=f"{tmp_path / POLICY_FILE} is not a valid"):
        read_policy_spec(tmp_path)


def test_a_file_written_before_the_frame_position_prompts_the_frame_first(tmp_path):
    legacy = {key: value for key, value in asdict(PLAN).items() if key != "frame_position"}
    (tmp_path / POLICY_FILE).write_text(json.dumps(legacy))
    assert trained_frame_position(tmp_path) == "before_question"
    write_policy_spec(tmp_path, PolicySpec(**{**legacy, "frame_position": "after_question"}))
    assert trained_frame_position(tmp_path) == "after_question"
    with pytest.raises(PolicyFileError, match="frame_position must be one of"):
        (tmp_path / POLICY_FILE).write_text(json.dumps({**legacy, "frame_position": "after"}))
        read_policy_spec(tmp_path)


def test_an_unknown_executor_is_refused():
    with pytest.raises(ValueError, match="execution"):
        PolicySpec(**{**asdict(PLAN), "execution": "sprint"})


def test_plans_run_latency_aware_and_single_actions_stop_and_wait():
    assert recommended_execution(1) == "stop_and_wait"
    assert recommended_execution(2) == "latency_aware"
    assert json.loads(json.dumps(asdict(PLAN)))["execution"] == "latency_aware"
