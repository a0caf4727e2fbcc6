"""What each install gets: the core is the robot's GGUF node, every heavier job is an extra."""

import re
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

from setuptools import find_packages

REPO = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
EXTRAS = PROJECT["optional-dependencies"]
WORKSTATION_ONLY = (
    "torch",
    "transformers",
    "peft",
    "accelerate",
    "pandas",
    "pyarrow",
    "matplotlib",
    "rosbags",
    "tqdm",
    "mujoco",
    "bitsandbytes",
    "gguf",
)
"""Top-level modules the robot never needs (they come with ``data``, ``train``, ``sim``...)."""


def names(requirements: list[str]) -> set[str]:
    return {re.split(r"[\[<>=! ]", requirement)[0] for requirement in requirements}


def test_the_core_dependencies_are_what_the_gguf_node_needs_and_no_torch():
    assert names(PROJECT["dependencies"]) == {"numpy", "pillow", "pyyaml"}
    assert names(EXTRAS["edge"]) == {"llama-cpp-python"}
    assert "torch" in names(EXTRAS["train"])


def test_all_is_every_extra_but_the_second_ros_distribution():
    (everything,) = EXTRAS["all"]
    included = set(everything.removeprefix("litevla[").removesuffix("]").split(","))
    assert included == set(EXTRAS) - {"all", "ros-jazzy"}  # Jazzy's wheels clash with Kilted's


def test_the_robot_nodes_and_the_gguf_backend_import_without_workstation_packages():
    script = textwrap.dedent(
        f"""
        import sys

        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in {WORKSTATION_ONLY!r}:
                    raise ImportError(f"the robot side imported {{name}}")

        sys.meta_path.insert(0, Block())
        import litevla.cli, litevla.ros.infer_node, litevla.ros.node, litevla.ros.convert
        from litevla.runtime.gguf_backend import GgufPolicy
        from litevla.runtime import load_policy
        """
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]


def test_only_litevla_is_installed_and_roadmap_stays_in_the_checkout():
    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text())
    find = pyproject["tool"]["setuptools"]["packages"]["find"]
    packages = find_packages(REPO, include=find["include"])
    assert "litevla.runtime" in packages
    assert {name.split(".")[0] for name in packages} == {"litevla"}
    assert (REPO / "roadmap" / "__init__.py").exists()
