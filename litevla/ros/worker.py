"""The inference node's worker, without rclpy: the newest frame in, a prediction to the executor.

Frames arrive at camera rate and a query takes far longer, so frames are never queued: a slot
holds the newest one and each arrival replaces it. The worker takes the slot's frame only when
the executor wants a frame taken at that time (:meth:`ChunkExecutor.wants_frame`: under
``latency_aware`` only frames taken after the running chunk took effect, so each decision sees
its predecessor's motion) and only then decodes it: decoding every frame on the subscription's
thread would cost the control timer's core for frames nobody uses.

Frame times are header stamps on the node's clock, the clock the executor and the control timer
run on. A stamp from the future (beyond a small tolerance for clock granularity) or older than
``max_frame_age_s`` is refused on arrival; a frame that does not decode is rejected when taken.
Both are counted and warned about, never raised: no input may stop the node.

Everything here takes its clock, policy and executor as arguments, so the tests drive it with a
fake clock and no threads (:meth:`NewestFrameWorker.step`).
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from litevla.control import ChunkExecutor
from litevla.data.transforms import FRAME_SHAPE
from litevla.policy import Policy, Prediction
from litevla.ros.convert import FrameError

COUNTED = (
    "refused_stamps",
    "rejected_frames",
    "policy_errors",
    "dropped_disabled",
    "dropped_old_instruction",
)
"""What the worker counts: frames refused on arrival for their stamp, frames that did not
decode, queries that raised, answers that finished after the operator disabled the node, and
answers to an instruction replaced while they were computed."""
FUTURE_TOLERANCE_S = 0.05
"""How far (s) a stamp may lie ahead of the node's clock: camera driver and node read the same
clock on one host, so more than this is a clock or driver fault, not jitter."""


@dataclass(frozen=True)
class Query:
    """One finished query, for ``/litevla/timing``."""

    prediction: Prediction
    frame_time_s: float
    """The frame's header stamp (s) on the node's clock."""
    decided_s: float
    """When the prediction reached the executor (s, node's clock)."""
    latency_s: float
    """Time the query took (s)."""
    executed: bool
    """Whether the executor took it (False: computed on a frame older than the limit)."""

    @property
    def frame_age_s(self) -> float:
        """Age of the frame when its prediction reached the executor."""
        return self.decided_s - self.frame_time_s


class NewestFrameWorker:
    """Runs the policy on the newest wanted frame and submits what it answers."""

    def __init__(
        self,
        policy: Policy,
        executor: ChunkExecutor,
        decode: Callable[[Any], np.ndarray],
        instruction: str,
        clock: Callable[[], float],
        max_frame_age_s: float,
        report: Callable[[Query], None] = lambda query: None,
        warn: Callable[[str, str], None] = lambda kind, text: None,
    ) -> None:
        self.policy, self.executor, self.decode = policy, executor, decode
        self.clock = clock
        self._instruction: str | None = instruction
        self._instruction_number = 0
        self.max_frame_age_s = max_frame_age_s
        self.report, self.warn = report, warn
        self.counts: Counter[str] = Counter(dict.fromkeys(COUNTED, 0))
        self._slot: tuple[Any, float] | None = None
        self._enabled = True
        self._running = True
        self._changed = threading.Condition()

    def offer(self, msg: Any, frame_time_s: float) -> None:
        """A frame arrived (any thread); it replaces the one waiting, if its stamp is sane."""
        now = self.clock()
        if frame_time_s > now + FUTURE_TOLERANCE_S:
            self._refuse(f"its stamp is {frame_time_s - now:.3f} s ahead of the node's clock")
        elif now - frame_time_s > self.max_frame_age_s:
            what = "zero (unset)" if frame_time_s == 0 else f"{now - frame_time_s:.3f} s old"
            self._refuse(f"its stamp is {what}; max_frame_age_s is {self.max_frame_age_s}")
        else:
            with self._changed:
                self._slot = msg, frame_time_s
                self._changed.notify()

    def _refuse(self, why: str) -> None:
        self._count("refused_stamps", f"refusing a frame: {why}")

    def _count(self, kind: str, text: str) -> None:
        self.counts[kind] += 1
        self.warn(kind, f"{text} ({self.counts[kind]} so far)")

    def set_enabled(self, enabled: bool) -> None:
        """The operator's override: disabled, no frame is taken and no answer submitted."""
        with self._changed:
            self._enabled = enabled
            if not enabled:
                self.executor.fault("disabled by the operator")
            self._changed.notify()

    @property
    def enabled(self) -> bool:
        return self._enabled

    @property
    def instruction(self) -> str | None:
        """What the next query asks; None while no valid instruction is set (no query runs)."""
        return self._instruction

    def set_instruction(self, instruction: str | None) -> None:
        """A new task: the running chunk, planned for the old one, stops, a query still
        computing for it is dropped, and the next query asks ``instruction``. None (an
        instruction that was refused) stops the robot until a valid one is set."""
        with self._changed:
            if instruction == self._instruction:
                return
            self._instruction = instruction
            self._instruction_number += 1
            self.executor.fault("instruction changed" if instruction else "no valid instruction")
            self._changed.notify()

    def stop(self) -> None:
        with self._changed:
            self._running = False
            self._changed.notify()

    def _take(self) -> tuple[Any, float] | None:
        """The waiting frame if the executor wants it now (caller holds the lock)."""
        if self._slot is None or not self._enabled or self._instruction is None:
            return None
        if self.clock() - self._slot[1] > self.max_frame_age_s:
            self._slot = None  # waited too long to be wanted: a newer frame will come
            return None
        if not self.executor.wants_frame(self._slot[1]):
            return None  # it stays: a newer frame replaces it, or the executor changes its mind
        taken, self._slot = self._slot, None
        return taken

    def step(self, timeout_s: float = 0.0) -> Query | None:
        """Wait up to ``timeout_s`` for a wanted frame and run one query on it."""
        with self._changed:
            taken = self._take()
            if taken is None and timeout_s > 0 and self._running:
                self._changed.wait(timeout_s)
                taken = self._take()
            instruction, number = self._instruction, self._instruction_number
        if taken is None or instruction is None:
            return None
        msg, frame_time_s = taken
        try:
            frame = self.decode(msg)
        except FrameError as error:
            self._count("rejected_frames", f"rejecting a frame: {error}")
            return None
        began = self.clock()
        try:
            prediction = self.policy.predict(frame, instruction)
        except Exception as error:  # any policy failure must stop the robot, never the node
            self.executor.fault(f"{type(error).__name__}: {error}")
            self._count("policy_errors", f"policy failed, stopping: {error!r}")
            return None
        with self._changed:  # not between an operator's disable and its fault
            if not self._running:  # stopped while the query ran: the node may be gone
                return None
            if not self._enabled:
                self.counts["dropped_disabled"] += 1
                return None
            if number != self._instruction_number:  # asked the task that was replaced
                self.counts["dropped_old_instruction"] += 1
                return None
            executed = self.executor.submit(prediction, frame_time_s)
        decided = self.clock()
        query = Query(prediction, frame_time_s, decided, decided - began, executed)
        self.report(query)
        return query

    def run(self, poll_s: float = 0.05) -> None:
        """Query until :meth:`stop` (the worker thread's body)."""
        while self._running:
            self.step(poll_s)


def warm_up(policy: Policy, instruction: str, clock: Callable[[], float] = time.monotonic) -> float:
    """Seconds one query takes, measured on a mid-grey frame before the node starts moving."""
    frame = np.full((*FRAME_SHAPE, 3), 128, dtype=np.uint8)
    began = clock()
    policy.predict(frame, instruction)
    return clock() - began
