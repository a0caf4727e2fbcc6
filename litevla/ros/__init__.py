"""ROS 2 nodes: inference with action chunking and a watchdog, capture, and the sim bridge.

Only this package imports rclpy. Here rclpy comes from the PyPI wheels of the ``ros`` (Kilted)
or ``ros-jazzy`` extra (x86_64); on a robot it is the system ROS 2. Nodes keep DDS discovery on
the local host unless the user chose a discovery setting: a robot that talks to a laptop sets
``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` itself.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, MutableMapping
from pathlib import Path

DISCOVERY_VARIABLES = ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY")
"""The user's discovery settings. Jazzy's rcl lets ``ROS_LOCALHOST_ONLY=1`` (deprecated there)
override the range, so a default for one would silently undo the user's choice of the other."""
OFF_LOOPBACK_VARIABLES = ("ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS")
"""Dropped from a loopback-only environment: a user's static peers are other addresses."""
FASTDDS_LOCALHOST_PROFILE = Path(__file__).with_name("fastdds_localhost.xml")
"""Fast DDS profile with one UDPv4 transport bound to 127.0.0.1 and no other transport."""


def keep_discovery_local(environ: MutableMapping[str, str] = os.environ) -> None:
    """Default this process to local-host discovery; call before ``rclpy.init``.

    Only when the user set neither of ``DISCOVERY_VARIABLES``: a user's ``SUBNET`` (or
    ``ROS_LOCALHOST_ONLY``) is left exactly as it is.
    """
    if not any(environ.get(name) for name in DISCOVERY_VARIABLES):
        environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


def loopback_environment(domain_id: int, base: Mapping[str, str] = os.environ) -> dict[str, str]:
    """Environment for a child ROS 2 process that can only talk over loopback.

    Local-host discovery whatever ``base`` says, the loopback-only Fast DDS profile and its own
    ``ROS_DOMAIN_ID``, so tests and the local launcher never reach another address or another
    run. Fast DDS 2 (Jazzy) reads the profile from ``FASTRTPS_DEFAULT_PROFILES_FILE``, Fast DDS 3
    (Kilted) from ``FASTDDS_DEFAULT_PROFILES_FILE``.
    """
    kept = {name: value for name, value in base.items() if name not in OFF_LOOPBACK_VARIABLES}
    return kept | {
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "ROS_DOMAIN_ID": str(domain_id),
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        "FASTDDS_DEFAULT_PROFILES_FILE": str(FASTDDS_LOCALHOST_PROFILE),
        "FASTRTPS_DEFAULT_PROFILES_FILE": str(FASTDDS_LOCALHOST_PROFILE),
    }


def sim_instruction(seed: int) -> str:
    """The instruction of simulated arena ``seed`` (its target colour), for nodes beside it."""
    from litevla.sim.suite import seed_arena

    return seed_arena(seed).instruction
