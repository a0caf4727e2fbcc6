"""Algorithm 1 step 4: the seeded train/val split, by episode, and reading frames of a split.

Neighbouring frames of one episode are near-duplicates, so splitting by frame would leak the
validation set into training; whole episodes go to one side.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np


def split_episodes(
    episodes: Iterable[str], val_fraction: float = 0.15, seed: int = 0
) -> dict[str, list[str]]:
    """Shuffle episode names with ``seed`` and put ``round(n * val_fraction)`` of them in val.

    With two or more episodes and ``0 < val_fraction < 1`` each side gets at least one.
    Returns ``{"train": [...], "val": [...]}``, each sorted; the input order does not matter.
    """
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"val_fraction must be in [0, 1), got {val_fraction}")
    names = sorted(set(episodes))
    count = len(names)
    val_count = round(count * val_fraction)
    if count >= 2 and val_fraction > 0:
        val_count = min(max(val_count, 1), count - 1)
    order = np.random.default_rng(seed).permutation(count)
    val = {names[i] for i in order[:val_count]}
    return {
        "train": [name for name in names if name not in val],
        "val": [name for name in names if name in val],
    }


def split_frames(dataset: Path, split: str, count: int) -> list[tuple[np.ndarray, str]]:
    """``count`` frames of a prepared dataset's ``split`` ("train" or "val") with their
    instructions (seeded)."""
    import pandas as pd
    from PIL import Image

    table = pd.read_parquet(dataset / "samples.parquet")
    rows = table[table["split"] == split]
    picks = np.random.default_rng(0).permutation(len(rows))[:count]
    return [
        (
            np.asarray(Image.open(dataset / rows["image"].iloc[i]).convert("RGB")),
            rows["instruction"].iloc[i],
        )
        for i in picks
    ]
