"""A policy that needs seconds per query, through ROS 2: steady commands, fresh chunks, safe stops.

The fake (``tests.ros.fakes:slow_oracle``) plans from the true pose and sleeps 1.0 s or 2.5 s
per query; every fifth query takes twice as long and answers a ``backward`` chunk that must be
discarded as computed on a frame older than ``max_frame_age_s``. Each execution policy runs on
the node's own clock at 1 s, and ``latency_aware`` at 2.5 s too. Rates and jitter come from the
``TwistStamped`` stamps the node sets when it publishes, so they measure the node, not this
listener. The rate is asserted everywhere, and that no gap between commands reaches the base's
timeout, where it would stop. The p99 jitter bar (< 5 ms) is held against what the host allows:
a bare process sleeping beside the nodes from their start (``scheduling_probe``) has periods as
uneven as the host makes them, measured the same way, which the node may add to its 5 ms; where
even that process is 5 ms off at p99 (other tenants hold the cores of a shared host) no bar
applies. The test prints the figures of both; ``litevla bench ros`` measures the node's.
"""

import json
import time

import numpy as np
import pytest
from geometry_msgs.msg import TwistStamped
from std_msgs.msg import String

from litevla.control import EXECUTION_POLICIES
from litevla.ros.convert import stamp_ns
from litevla.ros.parameters import STATUS_TOPIC, TIMING_TOPIC, SimBridgeParameters

from .conftest import period_jitter_ms
from .fakes import SlowOracle

ARENA = 1001
"""0.96 m from the target, 0.29 rad off it, nothing in the way."""
CONTACT_M = 0.17
"""Robot centre to target surface (m) at which the bumper touches (the base radius)."""
JITTER_BAR_MS = 5.0
"""The node's p99 jitter on a host that wakes a sleeping process on time."""


SETTINGS = [(1.0, execution) for execution in EXECUTION_POLICIES] + [(2.5, "latency_aware")]
"""Every executor at 1 s, and at 2.5 s the one a plan policy deploys with
(:func:`litevla.policy_spec.default_execution`): a run at 2.5 s lasts about a minute of real
time, and the executors share the code that drops a stale answer."""


@pytest.mark.parametrize(("latency_s", "execution"), SETTINGS)
def test_a_slow_policy_keeps_20_hz_executes_only_fresh_chunks_and_stops_safely(
    ros, scheduling_probe, latency_s, execution
):
    ros.env |= {
        "LITEVLA_TEST_LATENCY_S": str(latency_s),
        "LITEVLA_TEST_ARENA": str(ARENA),
        "LITEVLA_TEST_EXECUTION": execution,
    }
    max_frame_age_s = 1.6 * latency_s
    for topic, kind in (("/cmd_vel", TwistStamped), (TIMING_TOPIC, String), (STATUS_TOPIC, String)):
        ros.listen(topic, kind)
    ros.start("bridge", "sim_bridge", seed=ARENA, stamped=True)
    ros.start(
        "infer",
        "infer_node",
        backend="tests.ros.fakes:slow_oracle",
        stamped=True,
        execution=execution,
        max_frame_age_s=max_frame_age_s,
        max_duration_s=2 * latency_s + 1.0,
    )
    ros.wait_for(TIMING_TOPIC, 1, timeout_s=90)
    deadline, stopped_since = time.time() + 25 * latency_s + 20, None
    while time.time() < deadline:
        time.sleep(0.5)
        commands = ros.messages("/cmd_vel")[-20:]
        still = all(m.twist.linear.x == 0 and m.twist.angular.z == 0 for _, m in commands)
        stopped_since = (stopped_since or time.time()) if still else None
        if stopped_since and time.time() - stopped_since > 3 * latency_s + 1:
            break  # it has said stop, or stands still short of the target
    commands = [m for _, m in ros.messages("/cmd_vel")]
    timings = [json.loads(m.data) for _, m in ros.messages(TIMING_TOPIC)]
    statuses = [json.loads(m.data) for _, m in ros.messages(STATUS_TOPIC)]
    log = ros.log("infer")[-3000:]
    host_p99_ms = scheduling_probe.jitter_p99_ms()

    publish_ms = np.diff([stamp_ns(m.header.stamp) for m in commands]) / 1e6
    jitter_ms = period_jitter_ms(publish_ms)
    print(
        f"{execution}, latency {latency_s} s: {len(commands)} commands, median period "
        f"{np.median(publish_ms):.2f} ms, jitter p99 {np.percentile(jitter_ms, 99):.2f} ms, "
        f"max {jitter_ms.max():.2f} ms at period {int(publish_ms.argmax())} (a bare sleeper "
        f"beside it: p99 {host_p99_ms:.2f} ms, its longest period "
        f"{scheduling_probe.periods_ms.max():.1f} ms); {len(timings)} queries; final {statuses[-1]}"
    )
    assert len(commands) > 200
    span_s = (stamp_ns(commands[-1].header.stamp) - stamp_ns(commands[0].header.stamp)) / 1e9
    assert abs((len(commands) - 1) / span_s - 20.0) < 1.0, "20 Hz: the timer does not fall behind"
    timeout_ms = 1e3 * SimBridgeParameters().cmd_timeout_s
    assert publish_ms.max() < timeout_ms, "the base never goes without a command until it stops"
    if host_p99_ms < JITTER_BAR_MS:  # the host was not saturated
        bar_ms = JITTER_BAR_MS + host_p99_ms
        assert float(np.percentile(jitter_ms, 99)) < bar_ms, f"p99 jitter under {bar_ms:.2f} ms"

    stale = [t for t in timings if t["frame_age_s"] > max_frame_age_s]
    assert stale, "the fake's slow answers arrived on frames older than the limit"
    assert not any(t["executed"] for t in stale), "a stale chunk was executed"
    assert all(t["executed"] for t in timings if t["frame_age_s"] <= max_frame_age_s)
    assert all(t["execution"] == execution for t in timings)
    assert not any(m.twist.linear.x == -SlowOracle.POISON_MPS for m in commands), log

    assert all(s["collision_steps"] == 0 for s in statuses), statuses[-1]
    closest = min(s["distance_to_target_m"] for s in statuses)
    assert closest > CONTACT_M + 0.05, f"it pushed towards the target: {closest:.3f} m"
    start, final = statuses[0], statuses[-1]
    assert final["distance_to_target_m"] < start["distance_to_target_m"] - 0.3, "it drove"
    reached = final["reached_target"]
    print(f"reached the target: {reached} ({final['distance_to_target_m']:.2f} m left)")
    assert reached or stopped_since, "it reached the target or stands still short of it"
