"""The launch file against the package it launches.

``ros2 launch`` is not available here: PyPI has no ``launch_ros`` and its ``launch`` is a 2017
pre-release. So the launch file runs against stand-ins for ``launch`` and ``launch_ros`` that
record what it declares, and that is checked against ros/litevla_ros/setup.py, the nodes'
declared parameters and config/turtlebot4.yaml.
"""

import ast
import importlib
import importlib.util
import re
import sys
import tomllib
import types
from pathlib import Path

import pytest
import yaml

from litevla.ros.parameters import (
    CaptureParameters,
    InferParameters,
    SimBridgeParameters,
    defaults,
)

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "ros/litevla_ros"
LAUNCH_FILE = PACKAGE / "launch/litevla.launch.py"
LAUNCH_CLASSES = {
    "launch": ["LaunchDescription"],
    "launch.actions": ["DeclareLaunchArgument"],
    "launch.conditions": ["IfCondition", "LaunchConfigurationEquals"],
    "launch.substitutions": ["LaunchConfiguration", "PythonExpression"],
    "launch_ros": [],
    "launch_ros.actions": ["Node"],
}


class Recorded:
    """A launch entity or substitution that keeps its arguments."""

    def __init__(self, *args, **kwargs) -> None:
        self.args, self.kwargs = args, kwargs

    def __eq__(self, other: object) -> bool:
        return type(self) is type(other) and vars(self) == vars(other)


@pytest.fixture
def launch(monkeypatch):
    """The stand-in launch classes by name, and the launch file's entities."""
    classes = {}
    for module_name, names in LAUNCH_CLASSES.items():
        module = types.ModuleType(module_name)
        for name in names:
            classes[name] = type(name, (Recorded,), {})
            setattr(module, name, classes[name])
        monkeypatch.setitem(sys.modules, module_name, module)

    def share_directory(package: str) -> str:
        assert package == "litevla_ros", package
        return str(PACKAGE)  # the install space's share/litevla_ros has the same layout

    index = types.ModuleType("ament_index_python.packages")
    index.get_package_share_directory = share_directory
    monkeypatch.setitem(sys.modules, "ament_index_python", types.ModuleType("ament_index_python"))
    monkeypatch.setitem(sys.modules, "ament_index_python.packages", index)
    spec = importlib.util.spec_from_file_location("litevla_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    assert isinstance(description, classes["LaunchDescription"])
    return types.SimpleNamespace(entities=description.args[0], **classes)


def console_scripts() -> dict[str, str]:
    """``setup.py``'s console scripts: executable -> ``module:function``."""
    tree = ast.parse((PACKAGE / "setup.py").read_text())
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call) and n.keywords)
    entry_points = ast.literal_eval(next(k.value for k in call.keywords if k.arg == "entry_points"))
    return dict(line.replace(" ", "").split("=") for line in entry_points["console_scripts"])


NODE_PARAMETERS = {
    "litevla-infer": InferParameters,
    "litevla-capture": CaptureParameters,
    "litevla-sim-bridge": SimBridgeParameters,
}
"""Each executable's parameters, as its node declares them."""


def node_module(executable: str) -> types.ModuleType:
    return importlib.import_module(console_scripts()[executable].split(":")[0])


def node_name(module: types.ModuleType) -> str:
    """The name the node gives itself (``super().__init__("...")``), read without rclpy."""
    (name,) = re.findall(r'super\(\).__init__\("(\w+)"', Path(module.__file__).read_text())
    return name


def nodes(launch) -> list[Recorded]:
    return [entity for entity in launch.entities if isinstance(entity, launch.Node)]


def arguments(launch) -> dict[str, str]:
    """The declared launch arguments with their defaults."""
    declared = [e for e in launch.entities if isinstance(e, launch.DeclareLaunchArgument)]
    return {entity.args[0]: entity.kwargs["default_value"] for entity in declared}


def test_the_ament_package_installs_the_same_executables_as_pip():
    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    assert console_scripts().items() <= scripts.items()


def test_the_launch_file_starts_each_executable_under_the_name_its_node_takes(launch):
    launched = {node.kwargs["executable"]: node.kwargs["name"] for node in nodes(launch)}
    assert launched == {exe: node_name(node_module(exe)) for exe in console_scripts()}
    assert {node.kwargs["package"] for node in nodes(launch)} == {"litevla_ros"}


def test_mode_picks_inference_or_capture_and_sim_adds_the_bridge(launch):
    assert arguments(launch) == {
        "mode": "infer",
        "sim": "false",
        "params": str(PACKAGE / "config/turtlebot4.yaml"),
    }
    conditions = {node.kwargs["executable"]: node.kwargs["condition"] for node in nodes(launch)}
    assert conditions["litevla-infer"] == launch.LaunchConfigurationEquals("mode", "infer")
    assert conditions["litevla-capture"] == launch.LaunchConfigurationEquals("mode", "capture")
    assert conditions["litevla-sim-bridge"] == launch.IfCondition(launch.LaunchConfiguration("sim"))


def test_every_parameter_it_sets_is_declared_by_its_node_with_that_type(launch):
    params_file = Path(arguments(launch)["params"])
    sections = yaml.safe_load(params_file.read_text())
    by_name = {node.kwargs["name"]: node for node in nodes(launch)}
    assert set(sections) <= set(by_name), "a section for a node the launch file does not start"
    for name, section in sections.items():
        declared = defaults(NODE_PARAMETERS[by_name[name].kwargs["executable"]])
        for key, value in section["ros__parameters"].items():
            assert key in declared, f"{params_file.name}: {name}.{key} is not a parameter"
            # ROS refuses a value whose type differs from the declared default's (int vs float)
            assert type(value) is type(declared[key]), f"{name}.{key}: {value!r}"
        for extra in by_name[name].kwargs["parameters"][1:]:  # inline ones, after the file
            assert set(extra) <= set(declared), f"{name}: {sorted(extra)}"
