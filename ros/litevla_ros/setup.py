"""ament_python wrapper: installs the litevla ROS 2 executables and launch files for colcon.

The nodes live in the ``litevla`` Python package (``litevla.ros``), installed with pip into
the Python that ROS 2 uses; this package only registers them with ``ros2 run``/``ros2 launch``.
"""

from glob import glob

from setuptools import setup

PACKAGE = "litevla_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=[],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    entry_points={
        "console_scripts": [
            "litevla-infer = litevla.ros.infer_node:main",
            "litevla-capture = litevla.ros.capture_node:main",
            "litevla-sim-bridge = litevla.ros.sim_bridge:main",
        ]
    },
)
