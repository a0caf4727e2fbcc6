"""The sim bridge judges its episode on sim time, however late its physics timer fires."""

from types import SimpleNamespace

from geometry_msgs.msg import Twist
from rclpy.parameter import Parameter

from litevla.ros import sim_bridge
from litevla.sim.suite import family_seeds


def test_a_physics_timer_that_fires_late_changes_no_judged_tick(ros_context, monkeypatch):
    wall = SimpleNamespace(now=0.0)
    monkeypatch.setattr(sim_bridge, "time", SimpleNamespace(monotonic=lambda: wall.now))
    episode = {
        "seed": family_seeds("dev", "reach").start,  # a start outside every success zone
        "time_limit_s": 4.0,
        "stall_s": 1.5,
    }
    overrides = [Parameter(name, value=value) for name, value in episode.items()]
    bridge = sim_bridge.SimBridge(context=ros_context, parameter_overrides=overrides)
    try:
        bridge.on_cmd(Twist())  # the first command starts the episode
        bridge.command_reason = "stop"
        for _ in range(20):
            wall.now += 0.37  # a timer running late, at a period of its own
            bridge.on_cmd(Twist())  # fresh commands: the base never times out
            bridge.on_physics()
        judged = bridge.episode
        assert judged is not None and judged["outcome"] == "stalled"
        assert judged["time_s"] == 1.5, "30 judged ticks of 50 ms of sim time"
        assert len(judged["trajectory"]) == 31, "a pose at the start and at every tick"
        assert bridge.sim.time_s >= 7.0, "physics went on to the wall time"
    finally:
        bridge.shutdown()
        bridge.destroy_node()
