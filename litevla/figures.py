"""Figures drawn headless: the one place that picks matplotlib's backend and saves a plot."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any


@contextmanager
def saved_figure(path: Path, dpi: int = 120, **subplots: Any) -> Iterator[tuple[Any, Any]]:
    """``plt.subplots(**subplots)`` to draw on in the ``with`` block; afterwards the figure is
    laid out tight, saved to ``path`` at ``dpi`` and closed (also when drawing fails)."""
    import matplotlib

    matplotlib.use("Agg")  # no display on robots, CI or this project's build machine
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(**subplots)
    try:
        yield figure, axes
        figure.tight_layout()
        figure.savefig(path, dpi=dpi)
    finally:
        plt.close(figure)
