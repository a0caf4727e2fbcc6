"""Phase 3: task graph, velocity obstacles, shared state and the silent-peer fallback."""

import itertools
import math

import numpy as np
import pytest

from roadmap.multi_agent import (
    AgentState,
    AgentView,
    AvoidanceConfig,
    CoordinationConfig,
    FleetAgent,
    Neighbour,
    StateBus,
    Task,
    TaskGraph,
    avoiding_velocity,
)

DT_S = 0.1
CONFIG = CoordinationConfig()
CONTACT_M = 2 * CONFIG.avoidance.radius_m


def test_task_graph_orders_dependencies_and_refuses_bad_graphs() -> None:
    graph = TaskGraph(
        [
            Task("report", 0, 0, after=("scan_a", "scan_b")),
            Task("scan_a", 1, 0),
            Task("scan_b", 2, 0),
        ]
    )
    assert graph.order.index("report") > max(
        graph.order.index("scan_a"), graph.order.index("scan_b")
    )
    assert [t.name for t in graph.ready(done=())] == ["scan_a", "scan_b"]
    assert [t.name for t in graph.ready(done=("scan_a",))] == ["scan_b"]
    assert [t.name for t in graph.ready(done=("scan_a", "scan_b"))] == ["report"]
    with pytest.raises(ValueError, match="cycle: a after c after b after a"):
        TaskGraph(
            [
                Task("a", 0, 0, after=("c",)),
                Task("b", 0, 0, after=("a",)),
                Task("c", 0, 0, after=("b",)),
            ]
        )
    with pytest.raises(ValueError, match="unknown tasks"):
        TaskGraph([Task("a", 0, 0, after=("missing",))])
    with pytest.raises(ValueError, match="defined twice"):
        TaskGraph([Task("a", 0, 0), Task("a", 1, 1)])


def test_assignment_is_nearest_first_and_keeps_tasks_under_way() -> None:
    graph = TaskGraph(
        [Task("east", 3, 0), Task("west", -3, 0), Task("later", 0, 0, after=("east",))]
    )
    agents = {"r1": AgentView(-2.5, 0), "r2": AgentView(2.0, 0)}
    assert graph.assign(agents, done=()) == {"r1": "west", "r2": "east"}
    # r2 drifted west of r1 while on "east": it keeps its task instead of swapping mid-way
    agents = {"r1": AgentView(1.0, 0, task="west"), "r2": AgentView(-1.0, 0, task="east")}
    assert graph.assign(agents, done=()) == {"r1": "west", "r2": "east"}
    # a finished task frees its agent for the task that waited on it
    assert graph.assign({"r2": AgentView(3, 0, task="east")}, done=("east",)) == {"r2": "later"}


def test_velocity_obstacles_keep_head_on_robots_apart() -> None:
    """Two robots swap places along one line: each heads straight at the other."""
    position = {"a": np.array([-2.0, 0.0]), "b": np.array([2.0, 0.0])}
    goal = {"a": np.array([2.0, 0.0]), "b": np.array([-2.0, 0.0])}
    velocity = {"a": (0.0, 0.0), "b": (0.0, 0.0)}
    closest, widest = math.inf, 0.0
    for _ in range(300):
        chosen = {}
        for me, other in (("a", "b"), ("b", "a")):
            to_goal = goal[me] - position[me]
            distance = float(np.linalg.norm(to_goal))
            preferred = (
                tuple(to_goal / distance * min(0.3, distance)) if distance > 1e-9 else (0, 0)
            )
            neighbour = Neighbour(*position[other], *velocity[other])
            chosen[me] = avoiding_velocity(
                tuple(position[me]), velocity[me], preferred, [neighbour], 0.3
            )
        velocity = chosen
        for me in position:
            position[me] = position[me] + DT_S * np.array(velocity[me])
        closest = min(closest, float(np.linalg.norm(position["a"] - position["b"])))
        widest = max(widest, abs(position["a"][1]))
    assert closest >= CONTACT_M + 0.5 * AvoidanceConfig().margin_m
    assert widest > 0.1  # they swerved (straight lines would meet at the origin)
    for me in position:
        assert np.linalg.norm(position[me] - goal[me]) < 0.05


def run_fleet(
    graph: TaskGraph,
    starts: dict[str, tuple[float, float]],
    duration_s: float,
    silent_between: tuple[float, float] = (math.inf, math.inf),
) -> tuple[dict[str, FleetAgent], list[tuple[float, str, object]]]:
    """Three agents on one bus in a kinematic world; agent "c" stops stepping (crashed or out
    of radio range) during ``silent_between``. Returns the agents and (time, agent, command)."""
    bus = StateBus()
    agents = {name: FleetAgent(name, graph, bus.endpoint(name), CONFIG) for name in starts}
    position = {name: np.array(start, float) for name, start in starts.items()}
    log = []
    for tick in range(round(duration_s / DT_S)):
        now = tick * DT_S
        for name, agent in agents.items():
            if name == "c" and silent_between[0] <= now < silent_between[1]:
                continue
            command = agent.step(*position[name], now)
            position[name] = position[name] + DT_S * np.array([command.vx, command.vy])
            log.append((now, name, command))
        for a, b in itertools.combinations(position, 2):
            gap = float(np.linalg.norm(position[a] - position[b]))
            assert gap > CONTACT_M, f"{a} and {b} touched at t={now:.1f} s ({gap:.2f} m apart)"
    return agents, log


def finished(agents: dict[str, FleetAgent]) -> dict[str, str]:
    return {task: name for name, agent in agents.items() for task in agent.done}


GRAPH = TaskGraph(
    [
        Task("inspect_east", 1.5, 1.0),
        Task("inspect_west", -1.5, 1.0),
        Task("survey_north", 0.0, 2.0),
        Task("report", 0.0, -1.5, after=("inspect_east", "inspect_west", "survey_north")),
    ]
)
STARTS = {"a": (0.0, 0.0), "b": (1.0, -1.0), "c": (-1.0, -1.0)}


def test_three_robots_share_state_and_finish_the_task_graph() -> None:
    agents, log = run_fleet(GRAPH, STARTS, duration_s=40.0)
    assert set(finished(agents)) == set(GRAPH.tasks)
    assert len(set(finished(agents).values())) == 3  # the work was shared, no one did it all
    assert {command.mode for _, _, command in log} == {"coordinated"}
    report_time = min(now for now, name, c in log if c.task == "report")
    last_inspection = max(now for now, _, c in log if c.task in GRAPH.tasks["report"].after)
    assert report_time > last_inspection  # nobody started the report before its inputs


def test_a_silent_peer_degrades_the_fleet_and_its_task_passes_on() -> None:
    agents, log = run_fleet(GRAPH, STARTS, duration_s=75.0, silent_between=(3.0, 60.0))
    c_task = next(c.task for now, name, c in log if name == "c" and now < 3.0)
    assert c_task is not None
    timed_out = 3.0 + CONFIG.peer_timeout_s
    for now, name, command in log:
        if name == "c":
            continue
        if now < timed_out:
            assert command.mode == "coordinated", (now, name)
        elif timed_out + 2 * DT_S <= now < 60.0:  # a tick of slack for message latency
            assert command.mode == "degraded" and command.silent_peers == ("c",), (now, name)
            assert math.hypot(command.vx, command.vy) <= CONFIG.degraded_speed_mps + 1e-9
        elif now > 60.0 + DT_S / 2:  # "c" is heard again
            assert command.mode == "coordinated", (now, name)
    assert finished(agents)[c_task] in {"a", "b"}  # taken over while "c" was silent
    assert "report" in finished(agents)


def test_state_messages_round_trip_and_malformed_ones_name_the_problem() -> None:
    state = AgentState("a", 1.0, -2.0, 0.1, 0.0, task="scan", done=("x", "y"))
    assert AgentState.from_json(state.to_json()) == state
    with pytest.raises(ValueError, match="not an AgentState message"):
        AgentState.from_json('{"agent_id": "a", "x": 1}')
    with pytest.raises(ValueError, match="non-finite"):
        AgentState.from_json(state.to_json().replace('"x":1.0', '"x":NaN'))
