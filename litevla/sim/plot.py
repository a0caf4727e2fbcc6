"""Top-down plots of arenas and driven trajectories (matplotlib, headless)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from litevla.figures import saved_figure
from litevla.sim.world import Arena

if TYPE_CHECKING:
    from matplotlib.axes import Axes


def draw_arena(axis: Axes, arena: Arena) -> None:
    """Walls, boxes and cylinders of ``arena`` on a matplotlib axis, target outlined in black."""
    from matplotlib.patches import Circle, Polygon, Rectangle

    half = arena.size_m / 2
    axis.add_patch(Rectangle((-half, -half), 2 * half, 2 * half, fill=False, lw=2))
    for box in arena.boxes:
        c, s = math.cos(box.yaw), math.sin(box.yaw)
        corners = [
            (box.x + c * dx - s * dy, box.y + s * dx + c * dy)
            for dx, dy in (
                (-box.half_x, -box.half_y),
                (box.half_x, -box.half_y),
                (box.half_x, box.half_y),
                (-box.half_x, box.half_y),
            )
        ]
        axis.add_patch(Polygon(corners, color=box.rgb))
    for index, cylinder in enumerate(arena.cylinders):
        is_target = index == arena.target_index
        axis.add_patch(
            Circle(
                (cylinder.x, cylinder.y),
                cylinder.radius,
                facecolor=cylinder.rgb,
                edgecolor="black" if is_target else "none",
                lw=2,
            )
        )
    axis.set_xlim(-half - 0.1, half + 0.1)
    axis.set_ylim(-half - 0.1, half + 0.1)
    axis.set_aspect("equal")
    axis.set_xticks([])
    axis.set_yticks([])


def plot_trajectories(
    episodes: Sequence[tuple[Arena, Sequence[Sequence[float]], str]], path: Path, columns: int = 4
) -> None:
    """One panel per episode: its arena, the path driven (x, y, ...) and a title."""
    rows = max(1, math.ceil(len(episodes) / columns))
    size = (3 * columns, 3 * rows)
    with saved_figure(path, dpi=110, nrows=rows, ncols=columns, figsize=size, squeeze=False) as (
        _,
        axes,
    ):
        for axis in axes.flat[len(episodes) :]:
            axis.axis("off")
        for axis, (arena, poses, title) in zip(axes.flat, episodes, strict=False):
            draw_arena(axis, arena)
            if poses:
                xs, ys = [pose[0] for pose in poses], [pose[1] for pose in poses]
                axis.plot(xs, ys, color="black", lw=1.2)
                axis.plot(xs[0], ys[0], marker="o", color="black", ms=4)
            axis.set_title(title, fontsize=8)
