"""Policies with known misbehaviour, loaded by ``litevla-infer`` as ``tests.ros.fakes:<name>``."""

import os
import time

from litevla.policy import prediction_from_text


class Scripted:
    """Answers ``text`` for ``healthy`` queries, then does ``then`` (raise or stall).

    Where ``LITEVLA_TEST_GO_FILE`` is set, it answers ``waiting`` (default: ``text``) until that
    file exists and counts the healthy queries from then on. The test creates the file once its
    listeners hear the node: a fault that came while discovery was still under way would leave
    them nothing to compare with (on a loaded CI host, discovery outlasted ten 50 ms queries)."""

    def __init__(self, text: str, healthy: int = 10**9, then: str = "", waiting: str = "") -> None:
        self.text, self.healthy, self.then, self.calls = text, healthy, then, 0
        self.waiting = waiting or text

    def predict(self, image, instruction):
        go = os.environ.get("LITEVLA_TEST_GO_FILE")
        if go and not os.path.exists(go):
            time.sleep(0.05)
            return prediction_from_text(self.waiting, {"total": 0.05})
        self.calls += 1
        if self.calls > self.healthy:
            mark = os.environ.get("LITEVLA_TEST_FAULT_FILE")
            if mark and not os.path.exists(mark):  # the first failure's instant
                with open(mark, "w") as file:
                    file.write(repr(time.time()))
            if self.then == "raise":
                raise RuntimeError("the policy broke")
            time.sleep(3600)  # stall
        time.sleep(0.05)
        return prediction_from_text(self.text, {"total": 0.05})


def garbage(config):
    return Scripted("forward_0.2_3.0s now!")


def stop(config):
    return Scripted("stop")


def forward(config):
    return Scripted("forward_0.1_1.0s")


def forward_then_raise(config):
    return Scripted("forward_0.1_5.0s", healthy=10, then="raise")


def forward_then_stall(config):
    return Scripted("forward_0.1_5.0s", healthy=10, then="stall")


def plan_on_go(config):
    """``stop`` until the test's go file exists, then ``PLAN`` once, then a query that never
    returns."""
    return Scripted(PLAN, healthy=1, then="stall", waiting="stop")


PLAN = "turn_left_0.5_1.0s forward_0.1_1.0s stop"


class SlowOracle:
    """Plans from the robot's true state and answers ``LITEVLA_TEST_LATENCY_S`` later.

    A stand-in for a slow model that drives well: it reads ``/odom`` of the sim bridge (in the
    inference process, on a node of its own) and aims at the target of arena
    ``LITEVLA_TEST_ARENA`` with a chunk of ``2 * latency + 1`` s. While it thinks, the robot
    runs its previous answer (it stands still under ``stop_and_wait``, named by
    ``LITEVLA_TEST_EXECUTION``), so it plans from where that answer will have taken the robot
    by the time this one arrives (from the commanded velocity: the measured one lags behind a
    chunk that has just begun), and picks the speed that closes the remaining gap, never more,
    if the chunk runs in full from its arrival. Every execution policy runs a chunk at most
    that long from its arrival, so it never plans past the target. Every fifth query after the
    warm-up takes twice as long and answers ``backward``: a chunk that the executor must
    discard as computed on a frame older than the limit, so a backward command on
    ``/cmd_vel`` shows it was executed.
    """

    POISON_MPS = 0.05
    POISON = f"backward_{POISON_MPS}_1.0s"
    STOP_WITHIN_M = 0.32
    """Robot centre to target surface (m) where it plans to stop: inside the 0.35 m success
    radius, 0.15 m from touching."""
    APPROACH = (0.6, 0.1)
    """Within this distance (m) it drives at most this fast (m/s), as the operator slows
    down near the target: every timing error then costs half the distance."""

    def __init__(self, limits) -> None:
        import threading

        import rclpy
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor

        from litevla.sim.world import SimConfig, make_arena

        self.limits = limits
        self.latency_s = float(os.environ["LITEVLA_TEST_LATENCY_S"])
        self.target = make_arena(int(os.environ["LITEVLA_TEST_ARENA"]), SimConfig()).target
        self.state: tuple[float, float, float] | None = None
        self.running = (0.0, 0.0)  # linear m/s, angular rad/s of the previous answer
        self.calls = 0
        self.node = rclpy.create_node("litevla_test_oracle")
        self.node.create_subscription(Odometry, "/odom", self.on_odom, 10)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        threading.Thread(target=self.executor.spin, daemon=True).start()

    def on_odom(self, msg) -> None:
        import math

        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        self.state = p.x, p.y, 2 * math.atan2(q.z, q.w)

    def plan(self) -> str:
        import math

        from litevla.actions import Action, format_action
        from litevla.sim.world import wrap_angle

        if self.state is None:
            return "stop"
        x, y, yaw = self.state
        linear_mps, angular_radps = self.running
        gap_m = math.hypot(self.target.x - x, self.target.y - y) - self.target.radius
        bearing = wrap_angle(math.atan2(self.target.y - y, self.target.x - x) - yaw)
        gap_m -= linear_mps * self.latency_s  # where the running chunk takes it meanwhile
        bearing -= angular_radps * self.latency_s
        duration_s = round(2 * self.latency_s + 1.0, 1)
        if gap_m <= self.STOP_WITHIN_M + 0.02:
            return "stop"
        if abs(bearing) > 0.1:
            verb = "turn_left" if bearing > 0 else "turn_right"
            rate = abs(bearing) / duration_s
        else:
            top_mps = self.APPROACH[1] if gap_m < self.APPROACH[0] else 0.2
            verb, rate = "forward", min((gap_m - self.STOP_WITHIN_M) / duration_s, top_mps)
        rate = round(rate, 2)
        return format_action(Action(verb, rate, duration_s)) if rate > 0 else "stop"

    def predict(self, image, instruction):
        from litevla.actions import parse_action

        self.calls += 1
        slow = self.calls > 1 and self.calls % 5 == 0
        text = self.POISON if slow else self.plan()
        if not slow and os.environ.get("LITEVLA_TEST_EXECUTION") != "stop_and_wait":
            action = parse_action(text, self.limits)
            self.running = action.linear_x, action.angular_z
        time.sleep(self.latency_s * (2 if slow else 1))
        return prediction_from_text(text, {"total": self.latency_s}, self.limits)


def slow_oracle(config):
    return SlowOracle(config.limits)


def slow_forward(config):
    """``forward_0.1_5.0s`` after ``LITEVLA_TEST_LATENCY_S`` (1 s if unset)."""
    policy = Scripted("forward_0.1_5.0s")
    latency_s = float(os.environ.get("LITEVLA_TEST_LATENCY_S", "1.0"))

    def predict(image, instruction):
        time.sleep(latency_s)
        return prediction_from_text(policy.text, {"total": latency_s})

    policy.predict = predict
    return policy


class ByColour(Scripted):
    """Drives forward while the instruction names red, turns left for any other colour."""

    def predict(self, image, instruction):
        self.text = "forward_0.1_1.0s" if "red" in instruction else "turn_left_0.5_1.0s"
        return super().predict(image, instruction)


def by_colour(config):
    return ByColour("forward_0.1_1.0s")
