"""Real rclpy: nodes run as separate processes on loopback, in a ROS domain of their own."""

import importlib.metadata
import itertools
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

from litevla.ros import OFF_LOOPBACK_VARIABLES, loopback_environment
from litevla.ros.up import node_command

REPO = Path(__file__).resolve().parents[2]
DOMAINS = itertools.count(10 + os.getpid() % 40)
"""A fresh ROS_DOMAIN_ID per test (Fast DDS allows 0-232 on Linux), offset by pid so that two
test runs on one host do not share one."""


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

    def listen(self, topic: str, msg_type: type, qos: object = 10) -> None:
        self.received[topic] = []

        def record(msg: object) -> None:
            with self.lock:
                self.received[topic].append((time.time(), msg))

        self.node.create_subscription(msg_type, topic, record, qos)

    def messages(self, topic: str) -> list[tuple[float, object]]:
        with self.lock:
            return list(self.received[topic])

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
        logs = "\n".join(f"--- {n}\n{self.log(n)[-1500:]}" for n in self.processes)
        pytest.fail(f"{len(self.messages(topic))} < {count} messages on {topic}\n{logs}")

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


@pytest.fixture
def ros(tmp_path, monkeypatch):
    domain = next(DOMAINS)
    for name in OFF_LOOPBACK_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    for name, value in loopback_environment(domain, {}).items():
        monkeypatch.setenv(name, value)  # this process's listener: loopback only, too
    harness = Harness(domain, tmp_path)
    yield harness
    harness.close()
