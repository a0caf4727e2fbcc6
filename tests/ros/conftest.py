"""Real rclpy: nodes run as separate processes on loopback, in a ROS domain of their own."""

import importlib.metadata
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from litevla.ros import loopback_environment
from litevla.ros.up import node_command

from ..conftest import claim_loopback_domain

REPO = Path(__file__).resolve().parents[2]


def pytest_report_header(config) -> str:
    """Which ROS 2 ran (test_distribution.py asserts it): a run of tests/ros prints it first."""
    try:
        wheels = f"ros-rclpy {importlib.metadata.version('ros-rclpy')}"
    except importlib.metadata.PackageNotFoundError:
        wheels = "no ros-rclpy wheel"
    return f"ROS 2: {wheels}, ROS_DISTRO={os.environ.get('ROS_DISTRO', 'unset')}"


class Harness:
    """Starts node processes and records, with arrival times, what they publish."""

    def __init__(self, domain: int, tmp_path: Path) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.env = loopback_environment(domain) | {"PYTHONPATH": str(REPO)}
        self.tmp_path = tmp_path
        self.processes: dict[str, subprocess.Popen] = {}
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("litevla_test_listener", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list[tuple[float, object]]] = {}
        self.lock = threading.Lock()
        self.spinning = True
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while self.spinning:
            self.executor.spin_once(timeout_sec=0.05)

    def start(self, name: str, module: str, **parameters: object) -> subprocess.Popen:
        return self.spawn(name, node_command(module, parameters))

    def spawn(
        self, name: str, command: list[str], env: dict[str, str] | None = None
    ) -> subprocess.Popen:
        """Run ``command`` as node ``name``, in ``env`` (default: the harness's loopback one)."""
        log = (self.tmp_path / f"{name}.log").open("w")
        process = subprocess.Popen(
            command, env=env or self.env, stdout=log, stderr=subprocess.STDOUT
        )
        self.processes[name] = process
        return process

    def log(self, name: str) -> str:
        return (self.tmp_path / f"{name}.log").read_text()

    def log_tails(self) -> str:
        """The end of every node's log, for a failure message."""
        return "\n".join(f"--- {n}\n{self.log(n)[-3000:]}" for n in self.processes)

    def listen(self, topic: str, msg_type: type, qos: object = 10) -> None:
        self.received[topic] = []

        def record(msg: object) -> None:
            with self.lock:
                self.received[topic].append((time.time(), msg))

        self.node.create_subscription(msg_type, topic, record, qos)

    def messages(self, topic: str) -> list[tuple[float, object]]:
        with self.lock:
            return list(self.received[topic])

    def first_stop_after(self, instant: float) -> float | None:
        """Arrival time of the first zero /cmd_vel received after ``instant`` (None: none yet)."""
        for arrival, msg in self.messages("/cmd_vel"):
            if arrival > instant and msg.linear.x == 0.0 and msg.angular.z == 0.0:
                return arrival
        return None

    def wait_for(self, topic: str, count: int, timeout_s: float) -> list[tuple[float, object]]:
        deadline = time.time() + timeout_s
        while time.time() < deadline:
            if len(self.messages(topic)) >= count:
                return self.messages(topic)
            for name, process in self.processes.items():
                if process.poll() is not None:
                    code, log = process.returncode, self.log(name)[-3000:]
                    pytest.fail(f"{name} exited with {code}:\n{log}")
            time.sleep(0.05)
        for process in self.processes.values():
            process.send_signal(signal.SIGUSR1)  # each node prints its threads' stacks
        time.sleep(1.0)
        pytest.fail(
            f"{len(self.messages(topic))} < {count} messages on {topic}\n{self.log_tails()}"
        )

    def wait_until_matched(self, publisher: object, timeout_s: float = 60) -> None:
        """Block until a node subscribes to ``publisher``'s topic (discovery takes seconds on a
        loaded host, so a fixed sleep loses the first messages), then give the subscriber's own
        side of the match a moment: best-effort samples sent before it are dropped."""
        deadline = time.time() + timeout_s
        while publisher.get_subscription_count() < 1:
            if time.time() > deadline:
                topic = publisher.topic_name
                pytest.fail(f"nothing subscribed to {topic} in {timeout_s} s\n{self.log_tails()}")
            time.sleep(0.05)
        time.sleep(0.5)

    def stop(self, name: str, sig: int = signal.SIGINT) -> None:
        process = self.processes[name]
        if process.poll() is None:
            process.send_signal(sig)
            try:
                process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()

    def close(self) -> None:
        for name in self.processes:
            self.stop(name)
        self.spinning = False
        self.thread.join(timeout=2)
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


PERIOD_MS = 50.0
"""The control period of the nodes under test (20 Hz), and the bare sleeper's."""


def period_jitter_ms(periods_ms: np.ndarray) -> np.ndarray:
    """How far each period (ms between consecutive wakes or commands) was from 50 ms."""
    return np.abs(np.asarray(periods_ms) - PERIOD_MS)


SLEEPER = f"""
import signal, sys, time
signal.signal(signal.SIGINT, signal.default_int_handler)  # even where started with it ignored
period, woke, deadline = {PERIOD_MS / 1000}, [], time.monotonic()
try:
    while True:
        deadline += period
        time.sleep(max(0.0, deadline - time.monotonic()))
        woke.append(time.monotonic())
except KeyboardInterrupt:
    print(" ".join(f"{{1e3 * t:.3f}}" for t in woke))
"""


class SchedulingProbe:
    """A bare process that wakes every 50 ms beside the nodes and records when it woke.

    A node's timer can be no more punctual than the host lets a sleeping process be: where other
    tenants hold the cores, this probe is late too, and a jitter bar says nothing about the node.
    The load average cannot tell, since it does not count another container's processes. Its
    jitter is measured as the node's is, from one wake to the next: a single late wake-up
    moves two periods, so lateness alone would understate what the host does to a period."""

    def __init__(self) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-c", SLEEPER], stdout=subprocess.PIPE, text=True
        )

    def jitter_p99_ms(self) -> float:
        """Stop the probe; the 99th percentile of how far its periods were from 50 ms (its
        periods stay in :attr:`periods_ms`)."""
        self.process.send_signal(signal.SIGINT)
        out, _ = self.process.communicate(timeout=10)
        self.periods_ms = np.diff([float(v) for v in out.split()])
        return float(np.percentile(period_jitter_ms(self.periods_ms), 99))


@pytest.fixture
def scheduling_probe():
    """A :class:`SchedulingProbe` running from before the test starts its nodes."""
    probe = SchedulingProbe()
    yield probe
    probe.process.kill()
    probe.process.wait()


@pytest.fixture
def ros(tmp_path, monkeypatch):
    domain, lock = claim_loopback_domain(monkeypatch)  # this process's listener too
    harness = Harness(domain, tmp_path)
    yield harness
    harness.close()
    lock.close()
