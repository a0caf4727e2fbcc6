"""The data card: what a prepared dataset contains, how it was collected, and its known limits.

Generic: everything comes from ``samples.parquet``, ``manifest.json`` and the episodes'
``meta.json``, so sim recordings, ROS captures and imported bags get the same card.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from litevla.actions import VERBS
from litevla.data.recorder import write_json_atomic

COLLECTION_METHODS = {
    "sim": "scripted teleoperator driving the simulated robot (MuJoCo), recorded in-process",
    "ros": "human teleoperation on the robot, captured live from ROS 2 topics",
    "rosbag": "human teleoperation on the robot, imported from a rosbag2 recording",
    "lerobot": "imported from a LeRobotDataset v3.0 (litevla data import-lerobot)",
}
BOOKKEEPING_META = {"complete", "format_version", "num_frames", "num_commands", "duration_s"}
"""Meta fields the recorder writes itself; the others describe the environment."""
HISTOGRAM_BINS = 10
CATEGORICAL_MAX = 8
"""Meta fields with at most this many distinct values are listed in full."""
MINORITY_SHARE = 0.05
"""A class below this share of the samples is flagged as under-represented."""


def _stats(values: pd.Series) -> dict[str, Any]:
    counts, edges = np.histogram(values.to_numpy(dtype=float), bins=HISTOGRAM_BINS)
    return {
        "count": len(values),
        "mean": round(float(values.mean()), 4),
        "std": round(float(values.std(ddof=0)), 4),
        "min": round(float(values.min()), 4),
        "max": round(float(values.max()), 4),
        "histogram": {
            "edges": [round(float(e), 4) for e in edges],
            "counts": counts.tolist(),
        },
    }


def _environment(metas: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Each descriptive meta field: its few distinct values, a numeric range, or just a count.

    Structured per-episode fields (poses, trajectories, target dicts) are only counted: a
    card describes the collection, it does not copy it.
    """
    fields: dict[str, list[Any]] = {}
    for meta in metas.values():
        for key, value in meta.items():
            if key not in BOOKKEEPING_META:
                fields.setdefault(key, []).append(value)
    summary: dict[str, Any] = {}
    for key, values in sorted(fields.items()):
        distinct = {json.dumps(value, sort_keys=True) for value in values}
        numeric = all(
            isinstance(value, int | float) and not isinstance(value, bool) for value in values
        )
        if len(distinct) <= CATEGORICAL_MAX:
            summary[key] = {"distinct": len(distinct), "values": sorted(distinct)}
        elif numeric:
            summary[key] = {"distinct": len(distinct), "min": min(values), "max": max(values)}
        else:
            summary[key] = {"distinct": len(distinct)}
    return summary


def _describe(info: dict[str, Any]) -> str:
    if "values" in info:
        return ", ".join(info["values"])
    if "min" in info:
        return f"{info['distinct']} distinct, {info['min']:.4g} to {info['max']:.4g}"
    return f"{info['distinct']} distinct (per-episode, see meta.json)"


def _limits(samples: pd.DataFrame, manifest: dict[str, Any], sources: set[str]) -> list[str]:
    shares = samples["verb"].value_counts(normalize=True)
    limits = [
        "Labels are discrete actions derived from the operator's velocity commands "
        "(nearest-timestamp match, run-length durations); they inherit the operator's mistakes.",
        "Frames within an episode are strongly correlated; the split is by episode.",
    ]
    if sources == {"sim"}:
        limits.append("Simulation only: expect a sim-to-real gap in appearance and dynamics.")
    limits += [
        f"Class '{verb}' is {share:.1%} of the samples (under-represented)."
        for verb, share in shares.items()
        if share < MINORITY_SHARE
    ]
    missing = sorted(set(VERBS) - set(shares.index))
    if missing:
        limits.append(f"No samples of: {', '.join(missing)}.")
    if manifest["problems"]:
        limits.append(
            f"prepare reported {len(manifest['problems'])} problem(s); see manifest.json."
        )
    if manifest["split"]["val"] and len(manifest["split"]["val"]) < 3:
        limits.append("Fewer than 3 validation episodes: validation scores are noisy.")
    return limits


def card_contents(root: Path) -> dict[str, Any]:
    """The card as a dict (``card.json``); ``card.md`` renders the same."""
    samples = pd.read_parquet(root / "samples.parquet")
    manifest = json.loads((root / "manifest.json").read_text())
    episodes = sorted(samples["episode"].unique())
    metas = {
        name: json.loads((root / "episodes" / name / "meta.json").read_text()) for name in episodes
    }
    spans = samples.groupby("episode")["stamp_ns"].agg(lambda s: (s.max() - s.min()) / 1e9)
    sources = {str(meta.get("source")) for meta in metas.values()}
    per_class_split = pd.crosstab(samples["verb"], samples["split"])
    moving = samples[samples["verb"] != "stop"]
    return {
        "samples": len(samples),
        "episodes": len(episodes),
        "per_class": samples["verb"].value_counts().sort_index().to_dict(),
        "per_action": samples["action"].value_counts().sort_index().to_dict(),
        "per_split": {
            "samples": samples["split"].value_counts().sort_index().to_dict(),
            "episodes": {part: len(manifest["split"][part]) for part in ("train", "val")},
        },
        "per_class_per_split": {
            verb: {part: int(n) for part, n in row.items()}
            for verb, row in per_class_split.iterrows()
        },
        "episode_duration_s": _stats(spans),
        "speed": {
            "linear_mps": _stats(samples["linear"]),
            "angular_radps": _stats(samples["angular"]),
            "label_speed": _stats(moving["speed"]) if len(moving) else None,
            "label_duration_s": _stats(moving["duration_s"]) if len(moving) else None,
        },
        "sources": {
            source: sum(m.get("source") == source for m in metas.values())
            for source in sorted(sources)
        },
        "collection_method": {
            source: COLLECTION_METHODS.get(source, "unknown") for source in sorted(sources)
        },
        "environment": _environment(metas),
        "preprocess": manifest["preprocess"],
        "split": {
            **{key: manifest["split"][key] for key in ("seed", "val_fraction")},
            "fixed_at_recording": len(manifest["split"].get("fixed_by_source", [])),
        },
        "problems": len(manifest["problems"]),
        "samples_sha256": manifest["samples_sha256"],
        "known_limits": _limits(samples, manifest, sources),
    }


def _table(rows: dict[str, Any], header: tuple[str, str]) -> list[str]:
    lines = [f"| {header[0]} | {header[1]} |", "| --- | --- |"]
    return lines + [f"| {key} | {value} |" for key, value in rows.items()]


def _fixed_sides(episodes: int) -> str:
    """The split sentence's end when some episodes came with their side (``meta.json``)."""
    if not episodes:
        return ""
    return (
        f" {episodes} of them came with their side fixed at recording (`split` in meta.json: "
        "the episodes of one room on one side, recovery episodes in training); the seed drew "
        "the rest."
    )


def _markdown(card: dict[str, Any]) -> str:
    splits = ("train", "val")
    lines = [
        "# Dataset card",
        "",
        f"{card['samples']} labelled frames in {card['episodes']} episodes "
        f"(samples.parquet sha256 `{card['samples_sha256']}`).",
        "",
        "## Collection",
        "",
        *[
            f"- **{source}** ({card['sources'][source]} episodes): {method}"
            for source, method in card["collection_method"].items()
        ],
        "",
        "## Classes",
        "",
        "| class | " + " | ".join(splits) + " | total |",
        "| --- | " + " | ".join("---" for _ in splits) + " | --- |",
        *[
            f"| {verb} | "
            + " | ".join(str(row.get(part, 0)) for part in splits)
            + f" | {card['per_class'][verb]} |"
            for verb, row in card["per_class_per_split"].items()
        ],
        "",
        f"Split by episode (seed {card['split']['seed']}, val fraction "
        f"{card['split']['val_fraction']}): "
        + ", ".join(
            f"{part} {card['per_split']['episodes'][part]} episodes / "
            f"{card['per_split']['samples'].get(part, 0)} samples"
            for part in splits
        )
        + "."
        + _fixed_sides(card["split"]["fixed_at_recording"]),
        "",
        "## Statistics",
        "",
        "| quantity | mean | std | min | max |",
        "| --- | --- | --- | --- | --- |",
    ]
    quantities = {"episode duration (s)": card["episode_duration_s"]} | {
        name: stats for name, stats in card["speed"].items() if stats is not None
    }
    lines += [
        f"| {name} | {s['mean']} | {s['std']} | {s['min']} | {s['max']} |"
        for name, s in quantities.items()
    ]
    lines += ["", "## Environment", ""]
    lines += _table(
        {key: _describe(info) for key, info in card["environment"].items()},
        ("meta field", "values"),
    )
    preprocess = card["preprocess"]
    lines += [
        "",
        "## Preprocessing",
        "",
        f"Images {preprocess['frame_shape'][0]}x{preprocess['frame_shape'][1]} (height x width), "
        f"normalised by {preprocess['normalised_by']}; "
        f"{preprocess['online']}.",
        "",
        "## Known limits",
        "",
        *[f"- {limit}" for limit in card["known_limits"]],
        "",
    ]
    return "\n".join(lines)


def write_card(root: Path) -> Path:
    """Write ``card.json`` and ``card.md`` into a prepared dataset; returns the card.md path."""
    root = Path(root)
    card = card_contents(root)
    write_json_atomic(root / "card.json", card)
    path = root / "card.md"
    path.write_text(_markdown(card))
    return path
