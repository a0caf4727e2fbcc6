"""Shared state between robots, and one robot's coordination step on top of it.

Every tick a `FleetAgent` reads its peers' latest `AgentState` from a `StateTransport`,
works out the task assignment locally (`TaskGraph.assign`), picks a velocity with the
velocity-obstacle rule and publishes its own state. Over ROS 2 the transport is one DDS topic
(`roadmap.multi_agent.ros`); `StateBus` is the in-process reference with the same JSON.

Graceful degradation: a peer not heard from for ``peer_timeout_s`` is *silent*. Its last
known position becomes a static obstacle (it may not be avoiding us any more), it is left out
of the assignment so that its open task passes to a live robot, and this robot caps its own
speed at ``degraded_speed_mps`` until every peer is heard again. A robot whose own radio dies
sees every peer fall silent, and degrades the same way.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import Literal, Protocol

from roadmap.multi_agent.avoidance import AvoidanceConfig, Neighbour, avoiding_velocity
from roadmap.multi_agent.tasks import AgentView, TaskGraph


@dataclass(frozen=True)
class AgentState:
    """What a robot tells its peers each tick: pose (m) and velocity (m/s) in the shared map
    frame, the task it is on and the tasks it has finished. Nothing else crosses the link."""

    agent_id: str
    x: float
    y: float
    vx: float
    vy: float
    task: str | None = None
    done: tuple[str, ...] = ()

    def to_json(self) -> str:
        return json.dumps(asdict(self), separators=(",", ":"))

    @classmethod
    def from_json(cls, text: str) -> AgentState:
        """Decode one message; a malformed one raises ValueError naming what is wrong."""
        try:
            fields = json.loads(text)
            state = cls(
                agent_id=str(fields["agent_id"]),
                x=float(fields["x"]),
                y=float(fields["y"]),
                vx=float(fields["vx"]),
                vy=float(fields["vy"]),
                task=None if fields["task"] is None else str(fields["task"]),
                done=tuple(str(name) for name in fields["done"]),
            )
        except (ValueError, KeyError, TypeError) as error:
            raise ValueError(f"not an AgentState message ({error!r}): {text[:80]!r}") from error
        if not all(math.isfinite(v) for v in (state.x, state.y, state.vx, state.vy)):
            raise ValueError(f"AgentState from {state.agent_id!r} has a non-finite pose or twist")
        return state


class StateTransport(Protocol):
    """Carries `AgentState` between robots; implemented over a DDS topic and in process."""

    def publish(self, state: AgentState) -> None: ...

    def receive(self) -> list[AgentState]:
        """Peers' states that arrived since the last call (never this robot's own)."""
        ...


class StateBus:
    """In-process stand-in for one DDS topic: each message reaches every other endpoint."""

    def __init__(self) -> None:
        self._inboxes: dict[str, list[str]] = {}

    def endpoint(self, agent_id: str) -> BusEndpoint:
        if agent_id in self._inboxes:
            raise ValueError(f"agent {agent_id!r} already has an endpoint on this bus")
        self._inboxes[agent_id] = []
        return BusEndpoint(agent_id, self._inboxes)


class BusEndpoint:
    """One robot's `StateTransport` on a `StateBus`; messages travel as JSON, as on DDS."""

    def __init__(self, agent_id: str, inboxes: dict[str, list[str]]) -> None:
        self.agent_id = agent_id
        self._inboxes = inboxes

    def publish(self, state: AgentState) -> None:
        for agent_id, inbox in self._inboxes.items():
            if agent_id != self.agent_id:
                inbox.append(state.to_json())

    def receive(self) -> list[AgentState]:
        inbox = self._inboxes[self.agent_id]
        messages, inbox[:] = inbox[:], []
        return [AgentState.from_json(text) for text in messages]


@dataclass(frozen=True)
class CoordinationConfig:
    """Speeds and timeouts of one robot's coordination step."""

    max_speed_mps: float = 0.3
    """Top speed (m/s) while every known peer is heard from."""
    degraded_speed_mps: float = 0.1
    """Top speed (m/s) while any peer is silent."""
    peer_timeout_s: float = 1.0
    """A peer unheard for longer than this (s) is silent."""
    arrival_radius_m: float = 0.15
    """A task is done when the robot's centre is this close (m) to its place."""
    avoidance: AvoidanceConfig = field(default_factory=AvoidanceConfig)


Mode = Literal["coordinated", "degraded"]


@dataclass(frozen=True)
class FleetCommand:
    """One tick's output: the velocity to drive (m/s, map frame) and why."""

    vx: float
    vy: float
    task: str | None
    mode: Mode
    silent_peers: tuple[str, ...]


class FleetAgent:
    """One robot's view of the fleet; ``step`` is called at the control rate with sim or
    wall time, so everything here is tested without sleeping."""

    def __init__(
        self,
        agent_id: str,
        graph: TaskGraph,
        transport: StateTransport,
        config: CoordinationConfig = CoordinationConfig(),
    ) -> None:
        self.agent_id = agent_id
        self.graph = graph
        self.transport = transport
        self.config = config
        self.peers: dict[str, AgentState] = {}
        self.heard_s: dict[str, float] = {}
        self.task: str | None = None
        self.done: tuple[str, ...] = ()
        self.velocity = (0.0, 0.0)

    def step(self, x: float, y: float, now_s: float) -> FleetCommand:
        """Read peers, (re)assign, avoid and publish; ``(x, y)`` is this robot's position."""
        for state in self.transport.receive():
            self.peers[state.agent_id] = state
            self.heard_s[state.agent_id] = now_s
        silent = tuple(
            sorted(p for p in self.peers if now_s - self.heard_s[p] > self.config.peer_timeout_s)
        )
        live = {p: s for p, s in self.peers.items() if p not in silent}
        done = set(self.done).union(*(state.done for state in self.peers.values()))
        views = {p: AgentView(s.x, s.y, s.task) for p, s in live.items()}
        views[self.agent_id] = AgentView(x, y, self.task)
        self.task = self.graph.assign(views, done).get(self.agent_id)

        speed = self.config.degraded_speed_mps if silent else self.config.max_speed_mps
        preferred = (0.0, 0.0)
        if self.task is not None:
            goal = self.graph.tasks[self.task]
            distance = math.hypot(goal.x - x, goal.y - y)
            if distance <= self.config.arrival_radius_m:
                self.done, self.task = (*self.done, self.task), None
            else:
                approach = min(speed, distance) / distance  # slows down within 1 s of the goal
                preferred = ((goal.x - x) * approach, (goal.y - y) * approach)
        neighbours = [
            Neighbour(s.x, s.y, 0.0, 0.0, reciprocal=False)
            if p in silent
            else Neighbour(s.x, s.y, s.vx, s.vy)
            for p, s in self.peers.items()
        ]
        self.velocity = avoiding_velocity(
            (x, y), self.velocity, preferred, neighbours, speed, self.config.avoidance
        )
        self.transport.publish(
            AgentState(self.agent_id, x, y, *self.velocity, self.task, self.done)
        )
        return FleetCommand(
            *self.velocity, self.task, "degraded" if silent else "coordinated", silent
        )
