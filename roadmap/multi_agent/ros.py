"""`StateTransport` over ROS 2: `AgentState` as JSON in ``std_msgs/String`` on one DDS topic.

The only module of ``roadmap`` that imports rclpy. The caller owns the node and its context
and keeps discovery local as every LiteVLA process does (``litevla.ros.keep_discovery_local``
before ``rclpy.init``, or ``litevla.ros.loopback_environment`` for a child process); a fleet
on real radios widens that deliberately, never by default.
"""

from __future__ import annotations

import threading

from rclpy.node import Node
from std_msgs.msg import String

from roadmap.multi_agent.fleet import AgentState

FLEET_STATE_TOPIC = "/fleet/state"


class RosStateTransport:
    """Publishes this robot's state and queues every other robot's, dropping malformed ones.

    Callbacks run on whatever thread spins the node, hence the lock.
    """

    def __init__(self, node: Node, agent_id: str, topic: str = FLEET_STATE_TOPIC) -> None:
        self.node = node
        self.agent_id = agent_id
        self._publisher = node.create_publisher(String, topic, 10)
        self._subscription = node.create_subscription(String, topic, self._on_message, 10)
        self._inbox: list[AgentState] = []
        self._lock = threading.Lock()

    def _on_message(self, message: String) -> None:
        try:
            state = AgentState.from_json(message.data)
        except ValueError as error:
            self.node.get_logger().warning(f"dropped a fleet state message: {error}")
            return
        if state.agent_id != self.agent_id:  # DDS delivers our own messages back to us
            with self._lock:
                self._inbox.append(state)

    def publish(self, state: AgentState) -> None:
        self._publisher.publish(String(data=state.to_json()))

    def receive(self) -> list[AgentState]:
        with self._lock:
            states, self._inbox = self._inbox, []
        return states
