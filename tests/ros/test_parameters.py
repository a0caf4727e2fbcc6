"""Node parameters: importable without rclpy, validated at start, applied or refused at runtime."""

import subprocess
import sys

import pytest

from litevla.control import ExecutorConfig
from litevla.ros.parameters import (
    CaptureParameters,
    InferParameters,
    SimBridgeParameters,
    apply_changes,
    defaults,
    make_policy,
)
from litevla.runtime import PolicyConfig

from .conftest import REPO


def test_parameters_worker_and_make_policy_import_without_rclpy():
    code = (
        "import sys; sys.modules['rclpy'] = None\n"  # any import of rclpy now fails
        "import litevla.ros.parameters, litevla.ros.worker, litevla.ros.convert\n"
        "import litevla.ros.loop, litevla.ros.up\n"
        "print(sorted(litevla.ros.parameters.defaults(litevla.ros.parameters.InferParameters)))"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, check=False
    )
    assert result.returncode == 0, result.stderr
    assert "'stale_timeout_s'" in result.stdout and "'enabled_at_start'" in result.stdout


def test_defaults_are_the_dataclass_defaults_and_validate():
    for kind in (InferParameters, CaptureParameters, SimBridgeParameters):
        assert kind(**defaults(kind)) == kind()
    assert defaults(InferParameters)["execution"] == ""  # the policy's, from its policy.json
    assert defaults(InferParameters)["max_actions"] == 0


def test_the_executor_and_plan_length_default_to_the_policys_own(tmp_path):
    from litevla.policy_spec import PolicySpec, write_policy_spec

    write_policy_spec(
        tmp_path,
        PolicySpec(2, 3.0, 0.0, 224, "{instruction}. What is the next action?", "latency_aware"),
    )
    taken = InferParameters(checkpoint=str(tmp_path))
    assert taken.execution_policy() == "latency_aware"
    assert taken.executor_config(0.1).execution == "latency_aware"
    chosen = InferParameters(checkpoint=str(tmp_path), execution="stop_and_wait")
    assert chosen.executor_config(0.1).execution == "stop_and_wait"
    assert InferParameters(checkpoint=str(tmp_path / "none")).execution_policy() == "stop_and_wait"


@pytest.mark.parametrize(
    ("changes", "problem"),
    [
        ({"execution": "yolo"}, "execution 'yolo': choose from"),
        ({"control_rate_hz": 0.0}, "control_rate_hz must be a finite number > 0"),
        ({"stale_timeout_s": -1.0}, "stale_timeout_s must be a finite number >= 0"),
        ({"max_linear_mps": float("nan")}, "max_linear_mps must be a finite number > 0"),
        ({"instruction": "  "}, "the instruction is empty"),
        ({"instruction": "go " * 70}, "210 characters, more than 200"),
        ({"instruction": "go\nnow"}, r"control characters \('\\n'\)"),
        ({"max_actions": 5}, "1 to 4 actions; got max_actions=5"),
    ],
)
def test_invalid_parameters_are_refused_at_start_naming_the_field(changes, problem):
    with pytest.raises(ValueError, match=problem):
        InferParameters(**changes)


def test_runtime_changes_are_applied_only_to_runtime_fields_and_only_if_valid():
    start = InferParameters()
    lower, reason = apply_changes(start, {"max_linear_mps": 0.1, "instruction": "go"})
    assert reason == "" and lower.max_linear_mps == 0.1 and lower.instruction == "go"
    same, reason = apply_changes(start, {"max_linear_mps": -0.1})
    assert same is start and "max_linear_mps must be a finite number > 0" in reason
    same, reason = apply_changes(start, {"backend": "torch", "instruction": "go"})
    assert same is start and reason.startswith("backend cannot change while the node runs")
    same, reason = apply_changes(SimBridgeParameters(), {"seed": 3})
    assert same == SimBridgeParameters() and "restart it with -p seed:=VALUE" in reason


@pytest.mark.parametrize(("cores", "threads"), [(1, 1), (2, 1), (4, 3)])
def test_inference_threads_left_at_zero_leave_a_core_to_the_control_loop(
    monkeypatch, cores, threads
):
    monkeypatch.setattr("os.cpu_count", lambda: cores)
    assert InferParameters().policy_config().threads == threads
    assert InferParameters(threads=4).policy_config().threads == 4


def test_the_plan_length_and_limits_reach_the_policy():
    config = InferParameters(max_actions=1, max_duration_s=2.0).policy_config()
    assert (config.max_actions, config.limits.max_duration_s) == (1, 2.0)


def test_make_policy_takes_a_backend_name_or_module_callable():
    policy = make_policy("tests.ros.fakes:forward", PolicyConfig())
    assert policy.text == "forward_0.1_1.0s"
    with pytest.raises(ValueError, match="neither one of"):
        make_policy("no_such_backend", PolicyConfig())


def test_executor_limits_left_at_zero_cover_the_measured_latency_and_small_ones_are_refused():
    derived = InferParameters().executor_config(latency_s=2.5)
    assert derived.stale_timeout_s > 2.5 and derived.max_frame_age_s > 2.5
    fast = InferParameters().executor_config(latency_s=0.05)
    assert fast.stale_timeout_s == ExecutorConfig.stale_timeout_s, "the default covers it"
    chosen = InferParameters(stale_timeout_s=4.0, max_frame_age_s=3.0).executor_config(2.5)
    assert (chosen.stale_timeout_s, chosen.max_frame_age_s) == (4.0, 3.0)
    with pytest.raises(ValueError, match=r"stale_timeout_s=1.5 s does not exceed .* 2.5 s"):
        InferParameters(stale_timeout_s=1.5).executor_config(2.5)
    with pytest.raises(ValueError, match=r"max_frame_age_s=2.0 s does not exceed .* 2.5 s"):
        InferParameters(max_frame_age_s=2.0).executor_config(2.5)


def test_the_turtlebot4_config_sets_only_declared_parameters_and_derives_the_watchdog():
    import yaml

    config = yaml.safe_load((REPO / "ros/litevla_ros/config/turtlebot4.yaml").read_text())
    kinds = {
        "litevla_infer": InferParameters,
        "litevla_capture": CaptureParameters,
        "litevla_sim_bridge": SimBridgeParameters,
    }
    for node, kind in kinds.items():
        values = config[node]["ros__parameters"]
        assert set(values) <= set(defaults(kind)), (node, set(values) - set(defaults(kind)))
        kind(**values)  # and they validate
    infer = config["litevla_infer"]["ros__parameters"]
    assert infer["stale_timeout_s"] == 0.0 and infer["max_frame_age_s"] == 0.0
