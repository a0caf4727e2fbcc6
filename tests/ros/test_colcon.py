"""ros/litevla_ros built by colcon into a workspace, as on the robot, and run from there.

The workspace links the package in as the README says; the executables then run from the
install space with the TurtleBot 4 parameters file it installed, the sim bridge standing in
for the robot on the same topics (``ros2 run`` is no more than this; ``ros2 launch`` is not
available here, see test_launch.py).
"""

import ast
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("colcon_core", reason="needs the colcon extra")

from catkin_pkg.package import parse_package
from geometry_msgs.msg import TwistStamped
from std_msgs.msg import String

from litevla.ros.sim_bridge import STATUS_TOPIC

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "ros/litevla_ros"
EXECUTABLES = ("litevla-infer", "litevla-capture", "litevla-sim-bridge")
NOT_ON_PYPI = {"launch", "launch_ros"}
"""Packages of every ROS 2 distribution that have no PyPI wheel, so no local ament index."""


@pytest.fixture(scope="module")
def install(tmp_path_factory) -> Path:
    """``colcon build`` of a workspace whose src/ links to ros/litevla_ros; its install space."""
    workspace = tmp_path_factory.mktemp("ros2_ws")
    (workspace / "src").mkdir()
    (workspace / "src/litevla_ros").symlink_to(PACKAGE)
    colcon = Path(sys.executable).with_name("colcon")
    result = subprocess.run(
        [colcon, "--log-base", "log", "build", "--base-paths", "src"],
        cwd=workspace,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return workspace / "install"


def ament_packages() -> set[str]:
    """The ROS packages of this Python's distribution (the wheels' ament index)."""
    return {p.name for p in Path(sys.prefix, "share/ament_index/resource_index/packages").iterdir()}


def ros_imports() -> set[str]:
    """Top-level modules the nodes and the launch file import that are ROS packages."""
    sources = [*Path(REPO, "litevla/ros").glob("*.py"), *PACKAGE.glob("launch/*.launch.py")]
    names = set()
    for source in sources:
        for node in ast.walk(ast.parse(source.read_text())):
            if isinstance(node, ast.Import):
                names |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names.add(node.module.split(".")[0])
    return names & (ament_packages() | NOT_ON_PYPI)


def test_package_xml_names_a_package_of_this_distribution_for_every_ros_import():
    package = parse_package(PACKAGE / "package.xml")
    package.validate()
    depends = {dependency.name for dependency in package.exec_depends}
    assert package.get_build_type() == "ament_python"
    assert ros_imports() <= depends, ros_imports() - depends
    assert depends - ament_packages() == NOT_ON_PYPI, "not a package of this distribution"


def test_the_install_space_has_what_ros2_run_and_ros2_launch_look_for(install):
    prefix = install / "litevla_ros"
    for executable in EXECUTABLES:
        assert os.access(prefix / "lib/litevla_ros" / executable, os.X_OK), executable
    share = prefix / "share/litevla_ros"
    for installed in ("package.xml", "launch/litevla.launch.py", "config/turtlebot4.yaml"):
        assert (share / installed).read_bytes() == (PACKAGE / installed).read_bytes()
    script = "from ament_index_python.packages import get_package_share_directory as g\n"
    script += "print(g('litevla_ros'))"
    env = os.environ | {"AMENT_PREFIX_PATH": f"{prefix}{os.pathsep}{sys.prefix}"}
    found = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
    )
    assert Path(found.stdout.strip()) == share


def test_its_executables_drive_and_record_with_the_turtlebot_parameters(ros, install, tmp_path):
    prefix = install / "litevla_ros"
    site = next(prefix.glob("lib/python3*/site-packages"))
    env = ros.env | {
        "PYTHONPATH": f"{site}{os.pathsep}{REPO}",  # the install space, then tests.ros.fakes
        "AMENT_PREFIX_PATH": f"{prefix}{os.pathsep}{sys.prefix}",
    }
    params = [
        "--ros-args",
        "--params-file",
        str(prefix / "share/litevla_ros/config/turtlebot4.yaml"),
    ]

    def run(executable: str, *overrides: str) -> None:
        command = [str(prefix / "lib/litevla_ros" / executable), *params]
        for override in overrides:
            command += ["-p", override]
        ros.spawn(executable, command, env)

    ros.listen("/cmd_vel", TwistStamped)  # the file says stamped, as TurtleBot 4 on Jazzy
    ros.listen("/litevla/action", String)
    ros.listen(STATUS_TOPIC, String)
    run("litevla-sim-bridge", "seed:=1001")  # an open arena: 2.5 m free ahead
    run("litevla-infer", "backend:=tests.ros.fakes:forward")
    dataset = tmp_path / "robot"
    run("litevla-capture", f"dataset:={dataset}")
    ros.wait_for("/litevla/action", 3, timeout_s=60)
    ros.wait_for(STATUS_TOPIC, 2, timeout_s=30)
    ros.wait_for("/cmd_vel", 10, timeout_s=10)
    start = json.loads(ros.messages(STATUS_TOPIC)[-1][1].data)["pose"]
    time.sleep(3.0)
    end = json.loads(ros.messages(STATUS_TOPIC)[-1][1].data)["pose"]
    assert ((end[0] - start[0]) ** 2 + (end[1] - start[1]) ** 2) ** 0.5 > 0.1, "it drove"
    assert ros.messages("/cmd_vel")[-1][1].twist.linear.x == 0.1
    ros.stop("litevla-capture", signal.SIGINT)
    assert ros.processes["litevla-capture"].returncode == 0, ros.log("litevla-capture")[-2000:]
    episode = dataset / "episodes/episode_000000"
    assert json.loads((episode / "meta.json").read_text())["complete"]
    assert len((episode / "frames.jsonl").read_text().splitlines()) >= 20, "10 Hz for 3 s"
    commands = [json.loads(line) for line in (episode / "commands.jsonl").read_text().splitlines()]
    assert any(command["linear"] == 0.1 for command in commands), commands[-5:]
