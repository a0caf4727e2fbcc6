"""The robot install: ``pip install '.[edge]'`` into a venv that has never seen torch, beside a
system ROS 2 (here: the PyPI wheels of the ``ros`` extra), runs ``litevla-infer`` with a GGUF
policy against the sim bridge (which runs from this venv, as a second machine would).

It needs this venv's torch only to export the GGUF, so it runs in the main venv, on Kilted.
llama-cpp-python comes from the wheel this venv was installed from where there is one (`make
setup` builds it from the same source distribution, for this CPU): building it again from
source took about 7 minutes of the suite's time on 2 cores and tested nothing the set-up had
not.
"""

import importlib.metadata
import json
import os
import shutil
import subprocess
import sys
import time
import tomllib
import urllib.parse
from pathlib import Path

import pytest

pytest.importorskip("torch", reason="exports its GGUF policy from the tiny torch policy")

from geometry_msgs.msg import Twist
from std_msgs.msg import String

from litevla.actions import parse_action
from litevla.edge.export import ExportConfig, export_gguf
from litevla.ros.infer_node import TIMING_TOPIC

REPO = Path(__file__).resolve().parents[2]
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
WORKSTATION_ONLY = ("torch", "transformers", "peft", "accelerate", "pandas", "matplotlib", "mujoco")
INHERITED = ("PYTHONPATH", "LD_LIBRARY_PATH", "_ROS_WHEELS_BOOTSTRAP_COMPLETE", "VIRTUAL_ENV")
"""This venv's paths: the robot's processes must find only their own installation (the ROS
wheels re-exec Python once with LD_LIBRARY_PATH set and mark it done in the environment)."""


def robot_environment(base: dict[str, str]) -> dict[str, str]:
    return {name: value for name, value in base.items() if name not in INHERITED}


def built_llama_cpp_wheels() -> list[str]:
    """pip's ``--find-links`` to the folder of the llama-cpp-python wheel this venv installed,
    if it was installed from a wheel file that is still there."""
    direct_url = importlib.metadata.distribution("llama-cpp-python").read_text("direct_url.json")
    url = json.loads(direct_url or "{}").get("url", "")
    wheel = Path(urllib.parse.urlparse(url).path)
    found = url.startswith("file:") and wheel.is_file()
    return ["--find-links", str(wheel.parent)] if found else []


def run(command: list, env: dict[str, str]) -> str:
    """``command`` outside the repository (``python -c`` would import the repo's copy first)."""
    result = subprocess.run(
        command, env=env, cwd=Path(command[0]).parent, capture_output=True, text=True, timeout=1800
    )
    assert result.returncode == 0, f"{command}:\n{result.stdout[-2000:]}{result.stderr[-3000:]}"
    return result.stdout


@pytest.fixture(scope="module")
def robot(tmp_path_factory) -> Path:
    """A fresh venv with the README's robot install, then the ROS 2 wheels; its bin/ folder."""
    root = tmp_path_factory.mktemp("robot")
    source = root / "litevla"
    for name in ("litevla", "roadmap"):  # a clean copy: the build leaves nothing in the repo
        shutil.copytree(REPO / name, source / name, ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, source / name)
    env = robot_environment(dict(os.environ)) | {"CMAKE_ARGS": "-DGGML_NATIVE=OFF"}
    began = time.monotonic()
    run([sys.executable, "-m", "venv", root / "venv"], env)
    pip = [root / "venv/bin/python", "-m", "pip", "install", "--quiet", "--progress-bar", "off"]
    run([*pip, *built_llama_cpp_wheels(), f"{source}[edge]"], env)
    run([*pip, *PYPROJECT["project"]["optional-dependencies"]["ros"]], env)
    print(f"robot venv installed in {time.monotonic() - began:.0f} s")
    return root / "venv/bin"


def test_the_robot_install_has_no_torch_and_runs_its_own_copy(robot):
    script = (
        "import importlib.util, litevla\n"
        f"print([m for m in {WORKSTATION_ONLY!r} if importlib.util.find_spec(m)])\n"
        "print(litevla.__file__)"
    )
    output = run([robot / "python", "-c", script], robot_environment(os.environ))
    installed, location = output.splitlines()
    assert installed == "[]", f"the robot install pulled in {installed}"
    assert Path(location).is_relative_to(robot.parent), location


def test_litevla_infer_from_the_robot_install_drives_with_a_gguf_policy(
    ros, robot, tiny_policy, tmp_path
):
    gguf = export_gguf(tiny_policy, tmp_path / "gguf", ExportConfig())  # Q4_0, as deployed
    for topic, kind in (("/cmd_vel", Twist), ("/litevla/action", String), (TIMING_TOPIC, String)):
        ros.listen(topic, kind)
    ros.start("bridge", "sim_bridge", seed=1001)
    command = [robot / "litevla-infer", "--ros-args", "-p", "backend:=gguf"]
    command += ["-p", f"checkpoint:={gguf}", "-p", "instruction:=drive to the red cylinder"]
    ros.spawn("infer", [str(part) for part in command], robot_environment(ros.env))
    actions = ros.wait_for("/litevla/action", 3, timeout_s=120)
    for _, action in actions:
        parse_action(action.data)  # the grammar holds on the robot's llama.cpp too
    ros.wait_for("/cmd_vel", 20, timeout_s=10)
    assert all(json.loads(msg.data)["parsed"] for _, msg in ros.messages(TIMING_TOPIC))
    assert "gguf policy on /camera/image_raw" in ros.log("infer")
    ros.stop("infer")
    assert ros.processes["infer"].returncode == 0, ros.log("infer")[-2000:]
