"""Action-chunk execution: steady velocity commands while the next query runs elsewhere.

The policy answers one action per query (``forward_0.2_3.0s``): a *chunk* of constant velocity
for its duration. A control loop calls :meth:`ChunkExecutor.command` at ``control_rate_hz``
and publishes what it returns; inference runs asynchronously and hands each prediction to
:meth:`ChunkExecutor.submit`.

Replacement policy: **the newest prediction replaces the running chunk at once.** It was
computed from a newer frame, so it knows more than the chunk it replaces. (openpi's action-chunk
broker finishes a chunk before it queries again; LeRobot's asynchronous client blends
overlapping chunks. With one action per query there is nothing to blend, and waiting for the
end of a 3 s chunk would ignore every newer frame.)

Zero velocity, always, when:

- the chunk has run for its duration and nothing newer has arrived;
- the action is ``stop`` (held until the next prediction);
- a prediction did not parse (it replaces the chunk, so a garbled answer stops the robot and
  never moves it);
- the policy raised (:meth:`ChunkExecutor.fault`);
- no prediction has arrived for ``stale_timeout_s`` (the watchdog: reasoning has stalled), even
  in the middle of a chunk.

The clock is injectable, so all of this is tested without ROS and without sleeping. The
executor is shared by the inference thread and the control timer, so its state is locked.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from litevla.actions import STOP, ActionParseError, SafetyLimits
from litevla.policy import Prediction


@dataclass(frozen=True)
class ExecutorConfig:
    """Control rate, watchdog and velocity limits of the chunk executor."""

    control_rate_hz: float = 20.0
    stale_timeout_s: float = 1.5
    """Longest wait for a fresh prediction before stopping; must exceed the policy's worst
    query latency."""
    limits: SafetyLimits = field(default_factory=SafetyLimits)

    def __post_init__(self) -> None:
        if not self.control_rate_hz > 0 or not self.stale_timeout_s > 0:
            raise ValueError("control_rate_hz and stale_timeout_s must be > 0")


@dataclass(frozen=True)
class Command:
    """One control tick's output: velocities (REP 103) and why they are what they are."""

    linear_x: float
    angular_z: float
    reason: str
    """``executing``, ``stop``, ``chunk_done``, ``unparsed``, ``fault``, ``stale``, ``idle`` or
    ``closed``."""


class ChunkExecutor:
    """Holds the running chunk and turns it into a velocity command at any instant."""

    def __init__(
        self, config: ExecutorConfig = ExecutorConfig(), clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.config = config
        self.clock = clock
        self._prediction: Prediction | None = None
        self._started = 0.0
        self._last_fresh = -float("inf")
        self._fault = ""
        self._closed = False
        self._lock = threading.Lock()

    def submit(self, prediction: Prediction) -> None:
        """Replace the running chunk with ``prediction``, starting now."""
        if prediction.parsed:
            try:
                self.config.limits.check(prediction.action)
            except ActionParseError as error:
                prediction = Prediction(
                    STOP, prediction.text, False, str(error), prediction.latency_s
                )
        with self._lock:
            self._prediction = prediction
            self._started = self._last_fresh = self.clock()
            self._fault = ""

    def fault(self, reason: str) -> None:
        """The policy failed: stop until the next prediction arrives."""
        with self._lock:
            self._fault = reason
            self._prediction = None

    def close(self) -> None:
        """Zero velocity from now on, whatever arrives later (shutting down)."""
        with self._lock:
            self._closed = True

    def command(self) -> Command:
        """The velocity to publish now."""
        with self._lock:
            prediction, started, fresh = self._prediction, self._started, self._last_fresh
            fault, closed = self._fault, self._closed
        now = self.clock()
        if closed:
            return Command(0.0, 0.0, "closed")
        if fault:
            return Command(0.0, 0.0, "fault")
        if prediction is None:
            return Command(0.0, 0.0, "idle")
        if now - fresh > self.config.stale_timeout_s:
            return Command(0.0, 0.0, "stale")
        if not prediction.parsed:
            return Command(0.0, 0.0, "unparsed")
        action = prediction.action
        if action.verb == "stop":
            return Command(0.0, 0.0, "stop")
        if now - started >= action.duration_s:
            return Command(0.0, 0.0, "chunk_done")
        return Command(action.linear_x, action.angular_z, "executing")
