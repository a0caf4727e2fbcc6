"""Phase 3 over real rclpy: three robots' nodes share state on one DDS topic, on loopback."""

import threading
import time

import pytest

from roadmap.multi_agent import FleetAgent, Task, TaskGraph

rclpy = pytest.importorskip("rclpy")


def test_robots_hear_each_other_over_dds_and_degrade_when_one_goes_silent(ros_context) -> None:
    from rclpy.executors import SingleThreadedExecutor

    from roadmap.multi_agent.ros import RosStateTransport

    context = ros_context
    executor = SingleThreadedExecutor(context=context)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    try:
        graph = TaskGraph([Task("east", 2, 0), Task("west", -2, 0), Task("north", 0, 2)])
        positions = {"r1": (0.0, 0.0), "r2": (1.0, -1.0), "r3": (-1.0, -1.0)}
        agents = {}
        for name in positions:
            node = rclpy.create_node(f"fleet_{name}", context=context)
            executor.add_node(node)
            agents[name] = FleetAgent(name, graph, RosStateTransport(node, name))
        spinner.start()

        def tick(names: tuple[str, ...]) -> dict:
            commands = {
                name: agents[name].step(*positions[name], time.monotonic()) for name in names
            }
            time.sleep(0.1)
            return commands

        def agreed(commands: dict) -> bool:
            """Everyone heard everyone, and the local assignments agree: one task each."""
            heard = all(len(agent.peers) == 2 for agent in agents.values())
            return heard and sorted(str(c.task) for c in commands.values()) == [
                "east",
                "north",
                "west",
            ]

        deadline = time.monotonic() + 15.0
        commands = tick(("r1", "r2", "r3"))
        while not agreed(commands):
            assert time.monotonic() < deadline, {
                n: (sorted(a.peers), a.task) for n, a in agents.items()
            }
            commands = tick(("r1", "r2", "r3"))
        assert {c.mode for c in commands.values()} == {"coordinated"}

        silent_since = time.monotonic()  # r3 stops publishing
        while time.monotonic() - silent_since < agents["r1"].config.peer_timeout_s + 0.5:
            commands = tick(("r1", "r2"))
        for name in ("r1", "r2"):
            assert commands[name].mode == "degraded" and commands[name].silent_peers == ("r3",)
    finally:
        executor.shutdown()
        spinner.join(timeout=2)
