"""Phase 3, multi-agent coordination: a TaskGraph, shared state, avoidance, degradation.

- `tasks`: `TaskGraph` of `Task` s with dependencies and a leaderless, deterministic
  assignment to agents.
- `avoidance`: sampled reciprocal velocity obstacles between disc-shaped agents.
- `fleet`: `AgentState` messages, the `StateTransport` interface with the in-process
  `StateBus`, and `FleetAgent`, one robot's coordination step with its silent-peer fallback.
- `ros`: `RosStateTransport`, the same messages over a ROS 2 topic (imports rclpy).

Nothing here imports rclpy except `roadmap.multi_agent.ros`.
"""

from roadmap.multi_agent.avoidance import AvoidanceConfig, Neighbour, avoiding_velocity
from roadmap.multi_agent.fleet import (
    AgentState,
    CoordinationConfig,
    FleetAgent,
    FleetCommand,
    StateBus,
    StateTransport,
)
from roadmap.multi_agent.tasks import AgentView, Task, TaskGraph

__all__ = [
    "AgentState",
    "AgentView",
    "AvoidanceConfig",
    "CoordinationConfig",
    "FleetAgent",
    "FleetCommand",
    "Neighbour",
    "StateBus",
    "StateTransport",
    "Task",
    "TaskGraph",
    "avoiding_velocity",
]
