"""Discovery defaults: loopback unless the user chose, and loopback always for child processes.

Only the environment is checked here; no test ever runs DDS off loopback.
"""

import subprocess
import sys
from pathlib import Path

import pytest

from litevla.ros import FASTDDS_LOCALHOST_PROFILE, keep_discovery_local, loopback_environment

REPO = Path(__file__).resolve().parents[2]


def test_with_no_discovery_setting_the_nodes_default_to_the_local_host():
    environ = {"HOME": "/home/ubuntu"}
    keep_discovery_local(environ)
    assert environ == {"HOME": "/home/ubuntu", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


@pytest.mark.parametrize(
    "user",
    [
        {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"},
        {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT"},
        {"ROS_LOCALHOST_ONLY": "0"},
        {"ROS_LOCALHOST_ONLY": "1"},
    ],
)
def test_a_users_discovery_setting_is_left_exactly_as_it_is(user):
    environ = dict(user)
    keep_discovery_local(environ)
    assert environ == user  # with SUBNET, no ROS_LOCALHOST_ONLY=1 to override it


def test_an_empty_variable_counts_as_unset():
    environ = {"ROS_AUTOMATIC_DISCOVERY_RANGE": ""}
    keep_discovery_local(environ)
    assert environ == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def test_a_node_process_keeps_the_users_subnet():
    """What ``run_node`` does before ``rclpy.init``, in a process of its own."""
    script = (
        "import os\nfrom litevla.ros import keep_discovery_local\nkeep_discovery_local()\n"
        "print(os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE'), "
        "os.environ.get('ROS_LOCALHOST_ONLY'))"
    )
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "PYTHONPATH": str(REPO)}
    result = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
    )
    assert result.stdout.split() == ["SUBNET", "None"]


def test_child_processes_are_held_to_loopback_whatever_the_user_set():
    user = {
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
        "ROS_LOCALHOST_ONLY": "0",
        "ROS_STATIC_PEERS": "192.0.2.7",
        "ROS_DOMAIN_ID": "3",
        "PATH": "/usr/bin",
    }
    env = loopback_environment(17, user)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert "ROS_LOCALHOST_ONLY" not in env and "ROS_STATIC_PEERS" not in env
    assert env["ROS_DOMAIN_ID"] == "17" and env["PATH"] == "/usr/bin"
    # Fast DDS 2 (Jazzy) and 3 (Kilted) read the loopback profile from different variables.
    profile = str(FASTDDS_LOCALHOST_PROFILE)
    assert env["FASTDDS_DEFAULT_PROFILES_FILE"] == env["FASTRTPS_DEFAULT_PROFILES_FILE"] == profile
    assert FASTDDS_LOCALHOST_PROFILE.is_file()
    assert user["ROS_LOCALHOST_ONLY"] == "0", "the caller's mapping is not changed"
