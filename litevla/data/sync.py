"""Algorithm 1 step 2: match frames to teleop commands by timestamp and label each frame.

Commands are labelled first, from the command stream alone: each command's discrete class
(verb and quantised speed) comes from ``label_from_velocity``, and its duration is the run
length, how long from that command the operator keeps commanding the same class. A command is
in effect from its stamp until the next command or ``command_timeout_ns`` later, whichever is
first (the robot's cmd_vel watchdog); the last command of an episode is held for the median
command period (for the timeout if it is the only one). Frames then take the label of the
nearest command within the tolerance. Commands must therefore be streamed at the teleop rate,
as ROS teleop nodes do, not logged only when they change.

A label may be a plan (``plan_actions`` > 1): the runs the operator drove from that command on,
one action each, until they cover the horizon. A gap in the commands (the watchdog stops the
robot) or a run of ``stop`` ends the plan with ``stop``; a tail shorter than half a duration
step is left out rather than rounded up to a whole one.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from litevla.actions import (
    MAX_PLAN_ACTIONS,
    STOP,
    Action,
    LabelThresholds,
    format_plan,
    label_from_velocity,
)


@dataclass(frozen=True)
class SyncReport:
    """Counts from matching one episode's frames to its commands."""

    frames: int
    matched: int
    unmatched: int
    """Frames with no command within the tolerance; they get no label."""
    invalid: int
    """Frames matched to a command beyond the safety limits; they get no label."""
    commands_reused: int
    """Commands matched to more than one frame (normal when frames outpace commands)."""
    duplicate_frame_stamps: int
    """Frames whose stamp equals an earlier frame's."""

    @classmethod
    def total(cls, reports: list[SyncReport]) -> SyncReport:
        """The counts of several episodes added up."""
        return cls(
            **{
                name: sum(getattr(report, name) for report in reports)
                for name in cls.__dataclass_fields__
            }
        )


def run_ends_ns(stamps_ns: np.ndarray, classes: list[object], timeout_ns: int) -> np.ndarray:
    """End stamp of the run of same-class, gap-free commands that starts at each command.

    ``stamps_ns`` must be sorted. A ``None`` class (an invalid command) never joins a run.
    """
    return _runs(stamps_ns, classes, timeout_ns)[0]


def _runs(
    stamps_ns: np.ndarray, classes: list[object], timeout_ns: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per command: its run's end stamp, the index of the command after the run, and whether
    the robot stood still (a gap in the commands) between the run's end and that command."""
    count = len(stamps_ns)
    if count == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool)
    periods = np.diff(stamps_ns)
    last_hold = int(np.median(periods)) if count > 1 else timeout_ns
    effect_ends = np.minimum(
        np.append(stamps_ns[1:], stamps_ns[-1] + last_hold), stamps_ns + timeout_ns
    )
    ends = effect_ends.copy()
    after = np.arange(1, count + 1)
    for i in range(count - 2, -1, -1):
        continues = effect_ends[i] == stamps_ns[i + 1] and classes[i] is not None
        if continues and classes[i] == classes[i + 1]:
            ends[i], after[i] = ends[i + 1], after[i + 1]
    gap = np.array([a < count and ends[i] < stamps_ns[a] for i, a in enumerate(after)])
    return ends, after, gap


def _plan(
    i: int,
    label: Callable[[int, float], Action],
    valid: list[bool],
    runs: tuple[np.ndarray, np.ndarray, np.ndarray],
    horizon_s: float,
    plan_actions: int,
) -> tuple[Action, ...]:
    """The plan that starts at command ``i``: its runs, one action each, cut at the horizon;
    ``label(j, seconds)`` labels command ``j`` held for that long."""
    run_s, after, gap = runs
    half_step = LabelThresholds().duration_step_s / 2
    plan: list[Action] = []
    left_s = horizon_s
    while i < len(valid) and valid[i] and len(plan) < plan_actions:
        if plan and left_s < half_step:
            break
        plan.append(label(i, min(run_s[i], left_s)))
        left_s -= run_s[i]
        if plan[-1].verb == "stop":
            break
        if gap[i] and len(plan) < plan_actions and left_s > 0:
            plan.append(STOP)
            break
        i = int(after[i])
    return tuple(plan)


def label_commands(
    commands: pd.DataFrame,
    command_timeout_ns: int,
    horizon_s: float = math.inf,
    plan_actions: int = 1,
) -> pd.DataFrame:
    """Add ``verb``, ``speed``, ``duration_s``, ``action`` and ``label_error`` to ``commands``.

    ``action`` is a plan of up to ``plan_actions`` actions covering at most ``horizon_s``
    (see ``PrepareConfig``); ``verb``, ``speed`` and ``duration_s`` are its first action's.

    ``commands`` needs ``stamp_ns``, ``linear`` and ``angular`` and is returned sorted by stamp.
    A command beyond the safety limits gets ``action=None`` and the reason in ``label_error``.
    """
    commands = commands.sort_values("stamp_ns", kind="stable").reset_index(drop=True)
    classes: list[object] = []
    errors: list[str | None] = []
    for linear, angular in zip(commands["linear"], commands["angular"], strict=True):
        try:
            # The class ignores duration; 0.0 only fills the argument.
            action = label_from_velocity(float(linear), float(angular), 0.0)
        except ValueError as error:
            classes.append(None)
            errors.append(str(error))
        else:
            classes.append((action.verb, action.speed))
            errors.append(None)
    if not 1 <= plan_actions <= MAX_PLAN_ACTIONS:
        raise ValueError(f"plan_actions must be 1 to {MAX_PLAN_ACTIONS}, got {plan_actions}")
    stamps = commands["stamp_ns"].to_numpy(dtype=np.int64)
    ends, after, gap = _runs(stamps, classes, command_timeout_ns)
    run_s = (ends - stamps) / 1e9
    linears, angulars = commands["linear"].to_numpy(float), commands["angular"].to_numpy(float)

    def label(j: int, seconds: float) -> Action:
        return label_from_velocity(float(linears[j]), float(angulars[j]), seconds)

    valid = [cls is not None for cls in classes]
    runs = (run_s, after, gap)
    plans = [
        _plan(i, label, valid, runs, horizon_s, plan_actions) if ok else None
        for i, ok in enumerate(valid)
    ]
    firsts = [None if plan is None else plan[0] for plan in plans]
    return commands.assign(
        verb=[None if a is None else a.verb for a in firsts],
        speed=[np.nan if a is None else a.speed for a in firsts],
        duration_s=[np.nan if a is None else a.duration_s for a in firsts],
        action=[None if plan is None else format_plan(plan) for plan in plans],
        label_error=errors,
    )


def match_frames(
    frames: pd.DataFrame, labelled_commands: pd.DataFrame, tolerance_ns: int, lookahead_ns: int = 0
) -> tuple[pd.DataFrame, SyncReport]:
    """Nearest-stamp join of ``frames`` (``stamp_ns``, ...) to ``label_commands`` output.

    Returns every frame, sorted by stamp, with the command columns (``command_stamp_ns``,
    ``linear``, ``angular``, ``verb``, ``speed``, ``duration_s``, ``action``, ``label_error``)
    filled where a command lies within ``tolerance_ns`` of the frame's stamp plus
    ``lookahead_ns`` (see ``PrepareConfig.lookahead_s``), and NaN/None otherwise.
    """
    left = frames.sort_values("stamp_ns", kind="stable").reset_index(drop=True)
    left = left.assign(stamp_ns=left["stamp_ns"].astype("int64") + lookahead_ns)
    right = labelled_commands.rename(columns={"stamp_ns": "command_stamp_ns"})
    right = right.assign(stamp_ns=right["command_stamp_ns"]).sort_values("stamp_ns", kind="stable")
    joined = pd.merge_asof(
        left.astype({"stamp_ns": "int64"}),
        right.astype({"stamp_ns": "int64"}),
        on="stamp_ns",
        direction="nearest",
        tolerance=int(tolerance_ns),
    )
    joined["stamp_ns"] -= lookahead_ns
    has_command = joined["command_stamp_ns"].notna()
    valid = has_command & joined["action"].notna()
    uses = joined.loc[has_command, "command_stamp_ns"].value_counts()
    report = SyncReport(
        frames=len(joined),
        matched=int(valid.sum()),
        unmatched=int((~has_command).sum()),
        invalid=int((has_command & ~valid).sum()),
        commands_reused=int((uses > 1).sum()),
        duplicate_frame_stamps=int(joined["stamp_ns"].duplicated().sum()),
    )
    return joined, report
