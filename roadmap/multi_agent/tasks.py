"""The TaskGraph: tasks at places, the tasks each must wait for, and who does which.

Assignment is a pure function of what a robot knows (the graph, who is alive where, what is
done), so every robot can compute it locally and, with the same knowledge, all agree without a
leader. Agents keep the task they are on while it is still open; the remaining ready tasks go
greedily to the nearest free agent, closest pair first, ties broken by name.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class Task:
    """Something to do at (x, y) in the shared map frame (m), after the tasks in ``after``."""

    name: str
    x: float
    y: float
    after: tuple[str, ...] = ()


@dataclass(frozen=True)
class AgentView:
    """An agent as assignment sees it: where it is (m) and the task it is on, if any."""

    x: float
    y: float
    task: str | None = None


class TaskGraph:
    """Tasks with dependencies; rejects unknown dependencies and cycles when built."""

    def __init__(self, tasks: Iterable[Task]) -> None:
        self.tasks: dict[str, Task] = {}
        for task in tasks:
            if task.name in self.tasks:
                raise ValueError(f"task {task.name!r} is defined twice")
            self.tasks[task.name] = task
        for task in self.tasks.values():
            unknown = [name for name in task.after if name not in self.tasks]
            if unknown:
                raise ValueError(f"task {task.name!r} waits for unknown tasks {unknown}")
        self.order = self._topological_order()

    def _topological_order(self) -> tuple[str, ...]:
        """Names in an order that respects every dependency; raises on a cycle, naming it."""
        order: list[str] = []
        state: dict[str, str] = {}  # "open" while on the DFS path, "done" after

        def visit(name: str, path: list[str]) -> None:
            if state.get(name) == "done":
                return
            if state.get(name) == "open":
                cycle = [*path[path.index(name) :], name]
                raise ValueError(f"task dependencies form a cycle: {' after '.join(cycle)}")
            state[name] = "open"
            for dependency in sorted(self.tasks[name].after):
                visit(dependency, [*path, name])
            state[name] = "done"
            order.append(name)

        for name in sorted(self.tasks):
            visit(name, [])
        return tuple(order)

    def ready(self, done: Iterable[str]) -> list[Task]:
        """Open tasks whose dependencies are all done, in topological order."""
        done = set(done)
        return [
            self.tasks[name]
            for name in self.order
            if name not in done and done.issuperset(self.tasks[name].after)
        ]

    def assign(self, agents: Mapping[str, AgentView], done: Iterable[str]) -> dict[str, str]:
        """Agent name -> task name for every agent that has something to do now."""
        ready = {task.name: task for task in self.ready(done)}
        assignment: dict[str, str] = {}
        for name, agent in sorted(agents.items()):
            if agent.task in ready and agent.task not in assignment.values():
                assignment[name] = agent.task  # keep working on it: no swapping mid-way
        free_agents = {name: agents[name] for name in agents if name not in assignment}
        open_tasks = {name: task for name, task in ready.items() if name not in assignment.values()}
        pairs = sorted(
            (math.hypot(task.x - agent.x, task.y - agent.y), agent_name, task_name)
            for agent_name, agent in free_agents.items()
            for task_name, task in open_tasks.items()
        )
        for _, agent_name, task_name in pairs:
            if agent_name not in assignment and task_name not in assignment.values():
                assignment[agent_name] = task_name
        return assignment
