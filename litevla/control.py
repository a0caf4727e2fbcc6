"""Action-chunk execution: steady velocity commands while the next query runs elsewhere.

The policy answers a plan per query (``forward_0.2_3.0s``, or ``turn_left_0.5_1.0s
forward_0.2_2.5s``): a *chunk* of constant velocities, one action after the other, each for its
duration. A control loop calls :meth:`ChunkExecutor.command` at ``control_rate_hz``
and publishes what it returns; inference runs asynchronously, asks :meth:`ChunkExecutor.wants_frame`
whether a frame may be queried, and hands each prediction to :meth:`ChunkExecutor.submit` with
the time its frame was taken. The simulator's closed loop and the ROS 2 node both execute
through this class, so an action means the same over time everywhere.

Three execution policies (``ExecutorConfig.execution``), for a model that needs seconds:

- ``stop_and_wait``: the robot stands still while a query runs, then the chunk runs in full
  from its arrival; the next query waits for a frame taken after the chunk ended. Nothing
  moves on a stale view, but the robot moves only between queries. (openpi's action-chunk
  broker asks the model only when the running chunk is used up, so a slow model stops the
  robot in the same way.)
- ``replace_on_arrival``: the newest prediction replaces the running chunk when it arrives and
  runs in full from then on; queries run back to back on the newest frame. The robot keeps
  moving, but every chunk starts (and ends) one latency late: it overshoots by the distance
  covered during the query.
- ``latency_aware``: a chunk counts what the robot has already done of it. Its actions are
  matched, in order, against the motions the robot executed since the chunk's frame was taken
  (standing still counts for nothing); what agrees (the same verbs, by the distance or angle
  covered) is skipped, as if the chunk had started with its frame: a drive or turn computed on
  an old frame ends where it should have, not one latency late. From the first disagreement
  on it runs from its arrival, since the robot has done none of that (skipping by the clock
  alone would turn a correction shorter than the latency into nothing, for ever). The next
  query waits for a frame taken after the running chunk took effect, so each decision sees
  the motion of the one before. (LeRobot's asynchronous client time-stamps every action of a
  chunk and drops those whose time has passed, whether or not the robot did them, and asks for
  the next chunk before its queue runs out; here a skipped action is one the robot did.)

For every policy a prediction whose frame is older than ``max_frame_age_s`` on arrival is
discarded and counted (:attr:`ChunkExecutor.discarded`): it never moves the robot.

Zero velocity, always, when:

- the chunk has run for its duration and nothing newer has arrived;
- the chunk has reached ``stop`` (held until the next prediction);
- a prediction did not parse (it replaces the chunk, so a garbled answer stops the robot and
  never moves it);
- the policy raised (:meth:`ChunkExecutor.fault`);
- no prediction has arrived for ``stale_timeout_s`` while one is awaited (the watchdog:
  reasoning has stalled), even in the middle of a chunk. Under ``stop_and_wait`` no prediction
  is awaited while a chunk runs, so the watchdog counts from the chunk's end.

The clock is injectable (``time.monotonic``, a ROS clock, the simulator's time), so all of
this is tested without ROS and without sleeping. The executor is shared by the inference thread
and the control timer, so its state is locked.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Literal

from litevla.actions import STOP, Action, ActionParseError, Plan, SafetyLimits
from litevla.policy import Prediction

TIME_TOLERANCE_S = 1e-6
"""Slack in time comparisons: a clock that advances in float sums (the simulator's) would
otherwise run a chunk one control tick too long."""
ExecutionPolicy = Literal["stop_and_wait", "replace_on_arrival", "latency_aware"]
EXECUTION_POLICIES: tuple[ExecutionPolicy, ...] = (
    "stop_and_wait",
    "replace_on_arrival",
    "latency_aware",
)


@dataclass(frozen=True)
class ExecutorConfig:
    """Control rate, execution policy, watchdog and velocity limits of the chunk executor."""

    control_rate_hz: float = 20.0
    stale_timeout_s: float = 1.5
    """Longest wait for a fresh prediction before stopping; must exceed the policy's worst
    query latency (see :meth:`check_latency`)."""
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    execution: ExecutionPolicy = "stop_and_wait"
    """How a chunk computed on an old frame is executed (module docstring). The default serves
    a single-action policy, and never drives while a query runs; a policy's ``policy.json``
    names the one it should run with (``latency_aware`` for a plan policy, which keeps a slow
    model moving: ``experiments/latency``)."""
    max_frame_age_s: float = 1.5
    """A prediction whose frame is older than this on arrival is discarded; must exceed the
    policy's worst query latency."""

    def __post_init__(self) -> None:
        if not (self.control_rate_hz > 0 and self.stale_timeout_s > 0 and self.max_frame_age_s > 0):
            raise ValueError("control_rate_hz, stale_timeout_s and max_frame_age_s must be > 0")
        if self.execution not in EXECUTION_POLICIES:
            raise ValueError(f"execution {self.execution!r} is not one of {EXECUTION_POLICIES}")

    def check_latency(self, latency_s: float) -> None:
        """Refuse a policy that answers in ``latency_s``: its every answer would be stale."""
        for name in ("stale_timeout_s", "max_frame_age_s"):
            if getattr(self, name) <= latency_s:
                raise ValueError(
                    f"{name}={getattr(self, name)} s does not exceed the policy's latency of "
                    f"{latency_s:.3g} s: every answer would be stopped by the watchdog or "
                    f"discarded; raise {name} above it (e.g. to "
                    f"{_room_for(latency_s):.3g} s)"
                )

    def covering(self, latency_s: float) -> ExecutorConfig:
        """This config with ``stale_timeout_s`` and ``max_frame_age_s`` raised where they do not
        leave room for a policy that answers in ``latency_s``."""
        room = _room_for(latency_s)
        return replace(
            self,
            stale_timeout_s=max(self.stale_timeout_s, room),
            max_frame_age_s=max(self.max_frame_age_s, room),
        )


def _room_for(latency_s: float) -> float:
    """Watchdog and age limit for a policy of ``latency_s``: half of it again plus half a second,
    since queries vary and each may wait up to a camera period for a fresh frame."""
    return 1.5 * latency_s + 0.5


@dataclass(frozen=True)
class Command:
    """One control tick's output: velocities (REP 103) and why they are what they are."""

    linear_x: float
    angular_z: float
    reason: str
    """``executing``, ``stop``, ``chunk_done``, ``unparsed``, ``fault``, ``stale``, ``idle`` or
    ``closed``."""


Motion = tuple[str, float] | None
"""What the robot does at an instant: (verb, speed), or None when it stands still."""


def action_at(plan: Plan, elapsed_s: float) -> Action | None:
    """The action of ``plan`` in effect ``elapsed_s`` after it started: its ``stop`` once
    reached (held), None once its last motion has run out."""
    for action in plan:
        if action.verb == "stop" or elapsed_s < action.duration_s - TIME_TOLERANCE_S:
            return action
        elapsed_s -= action.duration_s
    return None


def motion_at(plan: Plan, elapsed_s: float) -> Motion:
    """The motion ``plan`` commands ``elapsed_s`` after it started (None: stopped or done)."""
    action = action_at(plan, elapsed_s)
    return None if action is None or action.verb == "stop" else (action.verb, action.speed)


def plan_boundaries(plan: Plan) -> list[float]:
    """Seconds after its start at which ``plan`` changes motion."""
    ends, total = [], 0.0
    for action in plan:
        if action.verb == "stop":
            break
        total += action.duration_s
        ends.append(total)
    return ends


@dataclass(frozen=True)
class _Executed:
    """A prediction as it ran: from ``arrived`` until ``ended``, its plan's clock at ``started``."""

    prediction: Prediction
    started: float
    arrived: float
    ended: float


class ChunkExecutor:
    """Holds the running chunk and turns it into a velocity command at any instant."""

    def __init__(
        self, config: ExecutorConfig = ExecutorConfig(), clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.config = config
        self.clock = clock
        self._prediction: Prediction | None = None
        self._started = 0.0
        """When the running chunk counts as started; its plan's times run from here."""
        self._arrived = -float("inf")
        """When the running chunk took effect."""
        self._history: list[_Executed] = []
        """Chunks that ran before the current one, newest last, for ``latency_aware``."""
        self._fault = ""
        self._closed = False
        self.discarded = 0
        """Predictions thrown away because their frame was older than ``max_frame_age_s``."""
        self._lock = threading.Lock()

    def submit(self, prediction: Prediction, frame_time_s: float) -> bool:
        """Execute ``prediction``, computed on a frame taken at ``frame_time_s`` (clock time).

        Returns False when it was discarded because its frame is too old.
        """
        if prediction.parsed:
            try:
                for action in prediction.plan:
                    self.config.limits.check(action)
            except ActionParseError as error:
                prediction = Prediction(
                    (STOP,), prediction.text, False, str(error), prediction.latency_s
                )
        now = self.clock()
        with self._lock:
            if now - frame_time_s > self.config.max_frame_age_s:
                self.discarded += 1
                return False
            self._end_running(now)
            done = 0.0
            if self.config.execution == "latency_aware" and prediction.parsed:
                done = self._already_done(prediction.plan, frame_time_s, now)
            self._prediction = prediction
            self._arrived = now
            self._started = now - done
            self._fault = ""
        return True

    def _end_running(self, now: float) -> None:
        """Move the running chunk into the history, which keeps what a frame may still see."""
        if self._prediction is not None:
            self._history.append(_Executed(self._prediction, self._started, self._arrived, now))
        horizon = now - self.config.max_frame_age_s
        self._history = [run for run in self._history if run.ended > horizon]

    def _executed_at(self, instant: float) -> Motion:
        """The motion the robot executed at ``instant`` (a past time), from the history."""
        for run in reversed(self._history):
            if run.arrived <= instant < run.ended:
                if not run.prediction.parsed or instant - run.arrived > self.config.stale_timeout_s:
                    return None
                return motion_at(run.prediction.plan, instant - run.started)
        return None

    def _already_done(self, plan: Plan, frame_time_s: float, now: float) -> float:
        """Seconds of ``plan`` the robot has executed since ``frame_time_s``: its motions since
        then, in order, matched against the plan's actions from the start, standing still
        counting for nothing; the match ends where the robot did something else.

        A motion counts by the distance (or angle) it covered, at the plan's speed: a drive at
        0.2 m/s for 1 s has done 2 s of a ``forward_0.1`` action, so a plan that slows down to
        stop at the target does not drive on for the distance the robot already covered. Where
        the robot went on with an action past the plan's end of it (turned further), the excess
        is left out, not taken as a disagreement: the plan's next action is matched against
        what the robot did next.
        """
        done, position = 0.0, 0
        left = [action.speed * action.duration_s for action in plan]
        """What each action has still to cover (m or rad)."""
        for (verb, speed), seconds in self._executed_since(frame_time_s, now):
            covered = speed * seconds
            while covered > TIME_TOLERANCE_S:
                if position == len(plan) or plan[position].verb != verb:
                    if position > 0 and plan[position - 1].verb == verb:
                        break  # the excess of the action just matched
                    return done
                action = plan[position]
                if action.speed <= 0:  # it stands still, which the robot did not
                    return done
                used = min(covered, left[position])
                done += used / action.speed
                covered -= used
                left[position] -= used
                if left[position] <= TIME_TOLERANCE_S:
                    position += 1
        return done

    def _executed_since(self, begin: float, now: float) -> list[tuple[Motion, float]]:
        """The motions the robot executed from ``begin`` to ``now``, with their seconds, in
        order, equal neighbours merged and standing still left out."""
        cuts = {now}
        for run in self._history:
            cuts |= {run.arrived, run.ended, run.arrived + self.config.stale_timeout_s}
            cuts |= {run.started + t for t in plan_boundaries(run.prediction.plan)}
        runs: list[tuple[Motion, float]] = []
        for end in sorted(t for t in cuts if begin < t <= now):
            motion = self._executed_at((begin + end) / 2)
            if motion is not None:
                if runs and runs[-1][0] == motion:
                    runs[-1] = (motion, runs[-1][1] + end - begin)
                else:
                    runs.append((motion, end - begin))
            begin = end
        return runs

    def wants_frame(self, frame_time_s: float) -> bool:
        """Whether a frame taken at ``frame_time_s`` may be sent to the policy now."""
        with self._lock:
            prediction, started, arrived = self._prediction, self._started, self._arrived
        if prediction is None or self.config.execution == "replace_on_arrival":
            return True
        if self.config.execution == "latency_aware":
            return frame_time_s >= arrived - TIME_TOLERANCE_S
        end = self._chunk_end(prediction, started, arrived) - TIME_TOLERANCE_S
        return self.clock() >= end and frame_time_s >= end

    @staticmethod
    def _chunk_end(prediction: Prediction, started: float, arrived: float) -> float:
        """When the chunk stops moving the robot (its arrival for stop and unparsed answers)."""
        if not prediction.parsed:
            return arrived
        return max(arrived, started + sum(action.duration_s for action in prediction.plan))

    def fault(self, reason: str) -> None:
        """The policy failed: stop until the next prediction arrives."""
        with self._lock:
            self._end_running(self.clock())
            self._fault = reason
            self._prediction = None

    def close(self) -> None:
        """Zero velocity from now on, whatever arrives later (shutting down)."""
        with self._lock:
            self._closed = True

    def command(self) -> Command:
        """The velocity to publish now."""
        with self._lock:
            prediction, started, arrived = self._prediction, self._started, self._arrived
            fault, closed = self._fault, self._closed
        now = self.clock()
        if closed:
            return Command(0.0, 0.0, "closed")
        if fault:
            return Command(0.0, 0.0, "fault")
        if prediction is None:
            return Command(0.0, 0.0, "idle")
        awaited_since = arrived
        if self.config.execution == "stop_and_wait":
            awaited_since = max(arrived, self._chunk_end(prediction, started, arrived))
        if now - awaited_since > self.config.stale_timeout_s:
            return Command(0.0, 0.0, "stale")
        if not prediction.parsed:
            return Command(0.0, 0.0, "unparsed")
        action = action_at(prediction.plan, now - started)
        if action is None:
            return Command(0.0, 0.0, "chunk_done")
        if action.verb == "stop":
            return Command(0.0, 0.0, "stop")
        return Command(action.linear_x, action.angular_z, "executing")
