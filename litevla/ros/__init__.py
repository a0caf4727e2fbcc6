"""ROS 2 nodes: inference with action chunking and a watchdog, capture, and the sim bridge.

Only this package imports rclpy. Here rclpy comes from the PyPI wheels of the ``ros`` extra
(ROS 2 Kilted, x86_64); on a robot it is the system ROS 2. Nodes keep DDS discovery on the
local host unless the environment already says otherwise (a robot that talks to a laptop sets
``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` itself).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

LOCALHOST_DISCOVERY = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_LOCALHOST_ONLY": "1"}
FASTDDS_LOCALHOST_PROFILE = Path(__file__).with_name("fastdds_localhost.xml")
"""Fast DDS profile with one UDPv4 transport bound to 127.0.0.1 and no other transport."""


def keep_discovery_local() -> None:
    """Default this process to local-host discovery; call before ``rclpy.init``."""
    for name, value in LOCALHOST_DISCOVERY.items():
        os.environ.setdefault(name, value)


def loopback_environment(domain_id: int, base: Mapping[str, str] = os.environ) -> dict[str, str]:
    """Environment for a child ROS 2 process that can only talk over loopback.

    Local-host discovery, the loopback-only Fast DDS profile and its own ``ROS_DOMAIN_ID``, so
    tests and the local launcher never reach another address or another run.
    """
    return {
        **base,
        **LOCALHOST_DISCOVERY,
        "ROS_DOMAIN_ID": str(domain_id),
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        "FASTDDS_DEFAULT_PROFILES_FILE": str(FASTDDS_LOCALHOST_PROFILE),
    }


def sim_instruction(seed: int) -> str:
    """The instruction of simulated arena ``seed`` (its target colour), for nodes beside it."""
    from litevla.sim.world import SimConfig, make_arena

    return make_arena(seed, SimConfig()).instruction
