"""How well the true target bearing and distance predict a simulated dataset's labels.

A one-frame policy can only learn what its frame shows. This privileged oracle reads, for each
validation frame, the target's bearing and distance from the recorded poses and answers with
the most common label among the nearest training frames (k-NN). Its exact-match is a ceiling
for a policy that perceives the target perfectly: when it is low, the labels depend on what a
frame cannot show (the operator's history, its path around obstacles), whatever the model.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

BEARING_SCALE_RAD = 0.02
"""A bearing difference of this many rad counts as far as ``DISTANCE_SCALE_M`` of distance."""
DISTANCE_SCALE_M = 0.05


def target_view(dataset: Path) -> pd.DataFrame:
    """The prepared samples with the target's ``bearing`` (rad, left positive) and ``distance``
    (robot centre to target surface, m) at each frame, from the episodes' recorded poses."""
    samples = pd.read_parquet(dataset / "samples.parquet")
    bearings = np.empty(len(samples))
    distances = np.empty(len(samples))
    for episode, rows in samples.groupby("episode").indices.items():
        meta = json.loads((dataset / "episodes" / episode / "meta.json").read_text())
        if not meta.get("trajectory"):
            raise ValueError(f"{episode}: meta.json has no trajectory; only sim recordings do")
        poses = np.asarray(meta["trajectory"])
        # one pose per camera tick; a frame's stamp is its tick's sim time plus a little jitter
        ticks = np.rint(samples["stamp_ns"].to_numpy()[rows] * meta["camera_hz"] / 1e9)
        x, y, yaw = poses[np.clip(ticks.astype(int), 0, len(poses) - 1)].T
        target = meta["target"]
        angle = np.arctan2(target["y"] - y, target["x"] - x) - yaw
        bearings[rows] = (angle + math.pi) % (2 * math.pi) - math.pi
        distances[rows] = np.hypot(target["x"] - x, target["y"] - y) - target["radius"]
    return samples.assign(bearing=bearings, distance=distances)


def label_ceiling(dataset: Path, neighbours: int = 5) -> float:
    """Validation exact-match (verb and speed) of the k-NN oracle on bearing and distance."""
    view = target_view(dataset)
    label = view["verb"] + "_" + view["speed"].round(2).astype(str)
    features = np.c_[view["bearing"] / BEARING_SCALE_RAD, view["distance"] / DISTANCE_SCALE_M]
    train = (view["split"] == "train").to_numpy()
    val = (view["split"] == "val").to_numpy()
    if not train.any() or not val.any():
        raise ValueError(f"{dataset}: needs both train and val samples")
    known, labels = features[train], label[train].to_numpy()
    correct = 0
    for point, truth in zip(features[val], label[val], strict=True):
        nearest = np.argsort(((known - point) ** 2).sum(axis=1))[:neighbours]
        votes = pd.Series(labels[nearest]).value_counts()
        correct += votes.index[0] == truth
    return correct / int(val.sum())
