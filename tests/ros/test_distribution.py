"""Which ROS 2 distribution ran: ``make test`` runs tests/ros on Kilted (.venv) and on Jazzy
(.venv-jazzy, the TurtleBot 4's), each with ``ROS_DISTRO`` set as a sourced ROS 2 sets it."""

import importlib.metadata
import os
from pathlib import Path

RCLPY_DISTRIBUTIONS = {"7.1": "jazzy", "9.1": "kilted"}
"""ros-rclpy release series of each distribution on PyPI (``ros-jazzy-rclpy`` pins 7.1.6)."""


def test_rclpy_is_the_distribution_the_run_asked_for():
    import rclpy

    version = importlib.metadata.version("ros-rclpy")
    distribution = RCLPY_DISTRIBUTIONS.get(version.rsplit(".", 1)[0])
    assert distribution, f"ros-rclpy {version} is neither Jazzy's 7.1 nor Kilted's 9.1"
    if expected := os.environ.get("ROS_DISTRO"):
        assert distribution == expected, f"ROS_DISTRO={expected} but ros-rclpy is {version}"
    files = importlib.metadata.distribution("ros-rclpy").locate_file("rclpy/__init__.py")
    assert Path(rclpy.__file__) == Path(files), "rclpy imported from another installation"
    if distribution == "jazzy":
        assert importlib.metadata.version("ros-jazzy-rclpy") == version
