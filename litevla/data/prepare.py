"""Algorithm 1 steps 2-4 over a recorded dataset: synchronise, preprocess, split, write tables.

Every defect in the input becomes a :class:`Problem` naming the file and what is wrong; the
affected frames or lines are left out and counted, never dropped silently. ``strict=True``
raises :class:`DatasetError` listing them all before anything is written.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from PIL import Image, UnidentifiedImageError

from litevla.actions import MAX_PLAN_ACTIONS
from litevla.data.recorder import FORMAT_VERSION, PNG_COMPRESS_LEVEL, write_json_atomic
from litevla.data.split import split_episodes
from litevla.data.sync import SyncReport, label_commands, match_frames
from litevla.data.transforms import FRAME_SHAPE, resize

SKIP_HINT = "re-record the episode or run prepare without --strict to skip it"
FRAME_FIELDS: dict[str, type] = {"index": int, "file": str, "stamp_ns": int}
COMMAND_FIELDS: dict[str, type] = {"stamp_ns": int, "linear": float, "angular": float}
SHOWN = 5
"""At most this many examples (line numbers, file names) per problem message."""


class DatasetError(ValueError):
    """Input that cannot become a dataset as it is: strict prepare's problems, a bad bag."""


@dataclass(frozen=True)
class Problem:
    """One defect: ``file`` is relative to the dataset root; ``message`` says what and the fix."""

    file: str
    message: str

    def __str__(self) -> str:
        return f"{self.file}: {self.message}"


@dataclass(frozen=True)
class PrepareConfig:
    """How prepare synchronises and preprocesses; stored in ``manifest.json``."""

    tolerance_ms: float = 100.0
    """Largest |frame stamp - command stamp| for a match; farther frames stay unlabelled."""
    command_timeout_ms: float = 500.0
    """A command stops being in effect this long after it if no new one arrives (watchdog)."""
    chunk_horizon_s: float = 0.5
    """Longest duration a label carries (s): the action chunk a policy is asked for.

    A label's duration is how long the operator keeps the command up, which a frame shows
    only near the end of a run. 0.5 s, the action language's shortest duration, makes every
    moving label one chunk long, so a frame decides its label; a 10 Hz policy answers five
    times within it. A policy answering every few seconds, like SmolVLM-256M on a Raspberry
    Pi 4, needs a longer horizon (e.g. 3.0), whose durations are then learned too.
    """
    plan_actions: int = 1
    """Most actions a label lists (1 to ``MAX_PLAN_ACTIONS``): with more than one, a label is
    the plan of the operator's next runs within ``chunk_horizon_s`` (``turn_left_0.5_1.0s
    forward_0.2_2.0s``), so a policy that needs seconds per query keeps the robot moving
    through the turn and the drive after it while the next query runs."""
    lookahead_s: float = 0.0
    """Seconds between a frame and the command it is labelled with: the query latency the
    policy is trained for, so that an answer arriving that long after its frame names what the
    operator did when it takes effect. That holds only while the robot moves during each query
    as the operator did, which one frame cannot show: from a standing start or after a short
    turn the policy skips a second of the operator's plan (``experiments/latency`` measures
    it). Frames with no command that long after them stay unlabelled."""
    frame_shape: tuple[int, int] = FRAME_SHAPE
    """(height, width) of training images; other sizes get a resized copy."""
    val_fraction: float = 0.15
    """Share of episodes (not frames) held out for validation."""
    split_seed: int = 0
    """Seed of the episode shuffle behind the split."""

    @property
    def label_window_s(self) -> float:
        """Seconds of commands a frame's label reads after it (lookahead, then one chunk): how
        long an episode recorded for this dataset must run past its last frame."""
        return self.chunk_horizon_s + self.lookahead_s

    def __post_init__(self) -> None:
        if not (self.tolerance_ms > 0 and self.command_timeout_ms > 0 and self.chunk_horizon_s > 0):
            raise ValueError(
                "PrepareConfig tolerance_ms, command_timeout_ms and chunk_horizon_s must be > 0"
            )
        if not (math.isfinite(self.lookahead_s) and self.lookahead_s >= 0):
            raise ValueError(f"PrepareConfig.lookahead_s must be >= 0, got {self.lookahead_s}")
        if not 1 <= self.plan_actions <= MAX_PLAN_ACTIONS:
            raise ValueError(
                f"PrepareConfig.plan_actions must be 1 to {MAX_PLAN_ACTIONS}, got "
                f"{self.plan_actions}"
            )
        if len(self.frame_shape) != 2 or min(self.frame_shape) < 1:
            raise ValueError(
                f"PrepareConfig.frame_shape must be (height, width), got {self.frame_shape!r}"
            )


@dataclass(frozen=True)
class PrepareReport:
    """What prepare found and wrote; ``summary()`` renders it for the CLI."""

    root: Path
    episodes: int
    """Episode directories found."""
    usable_episodes: int
    """Episodes with at least one labelled frame (the ones that are split)."""
    sync: SyncReport
    """Synchronisation counts over the usable episodes; ``sync.matched`` frames are the rows
    of ``samples.parquet``."""
    resized: int
    """Frames with a resized copy because they were not ``frame_shape``."""
    split_episodes: dict[str, int]
    split_samples: dict[str, int]
    problems: tuple[Problem, ...] = field(default=())

    def summary(self) -> str:
        sync = self.sync
        lines = [
            f"prepared {self.root}: {sync.matched} samples from {sync.frames} frames in "
            f"{self.usable_episodes}/{self.episodes} episodes",
            f"  unmatched (no command within tolerance): {sync.unmatched}, beyond safety "
            f"limits: {sync.invalid}, duplicate frame stamps: {sync.duplicate_frame_stamps}, "
            f"commands reused: {sync.commands_reused}, resized: {self.resized}",
            "  split: "
            + ", ".join(
                f"{name} {self.split_episodes[name]} episodes / {self.split_samples[name]} samples"
                for name in ("train", "val")
            ),
            f"  problems: {len(self.problems)}",
        ]
        lines += [f"    {problem}" for problem in self.problems]
        return "\n".join(lines)


@dataclass(frozen=True)
class EpisodeResult:
    """One episode after checks and synchronisation, before anything is written."""

    name: str
    meta: dict[str, Any]
    samples: pd.DataFrame
    """Labelled frames; ``needs_resize`` marks those not at the configured size."""
    sync: SyncReport


def _examples(items: list[Any]) -> str:
    shown = ", ".join(str(item) for item in items[:SHOWN])
    return shown + (f", ... ({len(items) - SHOWN} more)" if len(items) > SHOWN else "")


def _parse_line(line: str, fields: dict[str, type]) -> dict[str, Any] | str:
    """The record on one jsonl line, or why it is malformed."""
    try:
        record = json.loads(line)
    except json.JSONDecodeError as error:
        return f"not JSON ({error.msg})"
    if not isinstance(record, dict):
        return "not a JSON object"
    for name, kind in fields.items():
        value = record.get(name)
        if kind is float and isinstance(value, int | float) and not isinstance(value, bool):
            if not math.isfinite(value):
                return f"{name} is {value}"
            record[name] = float(value)
        elif not isinstance(value, kind) or isinstance(value, bool):
            return f"{name} is {value!r}, expected {kind.__name__}"
    return {name: record[name] for name in fields}


def read_jsonl(
    path: Path, fields: dict[str, type], rel: str, problems: list[Problem]
) -> pd.DataFrame:
    """Parse a frames/commands log; malformed lines (e.g. a crash's truncated tail) are reported."""
    rows: list[dict[str, Any]] = []
    bad: list[str] = []
    if not path.exists():
        problems.append(Problem(rel, f"is missing; {SKIP_HINT}"))
        return pd.DataFrame(columns=list(fields))
    for number, line in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        if not line.strip():
            continue
        parsed = _parse_line(line, fields)
        if isinstance(parsed, str):
            bad.append(f"line {number}: {parsed}")
        else:
            rows.append(parsed)
    if bad:
        problems.append(Problem(rel, f"{len(bad)} malformed line(s) skipped: {_examples(bad)}"))
    return pd.DataFrame(rows, columns=list(fields))


def read_streams(
    episode_dir: Path, rel: str, complete: bool, problems: list[Problem]
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The frame and command tables: from the parquet index of a closed episode, else the logs."""
    if complete:
        try:
            return (
                pd.read_parquet(episode_dir / "index.parquet"),
                pd.read_parquet(episode_dir / "commands.parquet"),
            )
        except (OSError, ValueError) as error:  # missing or unreadable; pyarrow's are ValueErrors
            reason = (
                "is missing" if isinstance(error, FileNotFoundError) else f"is unreadable ({error})"
            )
            problems.append(
                Problem(f"{rel}/index.parquet", f"{reason}; rebuilt from the jsonl logs")
            )
    frames = read_jsonl(episode_dir / "frames.jsonl", FRAME_FIELDS, f"{rel}/frames.jsonl", problems)
    commands_table = read_jsonl(
        episode_dir / "commands.jsonl", COMMAND_FIELDS, f"{rel}/commands.jsonl", problems
    )
    return frames, commands_table


def check_stamps(stamps: pd.Series, rel: str, what: str, problems: list[Problem]) -> None:
    """Report stamps that go backwards or repeat (in recording order)."""
    values = stamps.to_numpy(dtype=np.int64)
    backwards = np.flatnonzero(np.diff(values) < 0) + 1
    if len(backwards):
        problems.append(
            Problem(
                rel,
                f"{len(backwards)} {what} stamp(s) go backwards (at 0-based rows "
                f"{_examples(list(backwards))}); sorted by stamp before matching, check the "
                "recording clock",
            )
        )
    repeats = np.flatnonzero(stamps.duplicated().to_numpy())
    if len(repeats):
        problems.append(
            Problem(
                rel,
                f"{len(repeats)} duplicate {what} stamp(s) (at 0-based rows "
                f"{_examples(list(repeats))}); kept, but tied entries cannot be told apart in time",
            )
        )


def check_image(path: Path, rel: str) -> tuple[int, int] | Problem:
    """(height, width) of a readable RGB frame, or the problem with it."""
    if not path.exists():
        return Problem(rel, f"is listed but missing; {SKIP_HINT}")
    try:
        with Image.open(path) as image:
            image.load()
            mode, (width, height) = image.mode, image.size
    except UnidentifiedImageError:
        return Problem(rel, f"is not an image ({path.stat().st_size} bytes); {SKIP_HINT}")
    except (OSError, SyntaxError, ValueError) as error:
        kind = "truncated" if "truncated" in str(error) else f"corrupt ({error})"
        return Problem(rel, f"is {kind} ({path.stat().st_size} bytes); {SKIP_HINT}")
    if mode != "RGB":
        return Problem(rel, f"has mode {mode}, expected RGB; re-encode it as RGB")
    return height, width


def check_frames(
    episode_dir: Path,
    rel: str,
    frames: pd.DataFrame,
    size: tuple[int, int],
    problems: list[Problem],
) -> pd.DataFrame:
    """Keep readable frames, mark those needing a resize, report unreadable and unlisted files."""
    repeated = frames["index"].duplicated()
    if repeated.any():
        problems.append(
            Problem(
                f"{rel}/frames.jsonl",
                f"frame index repeated {int(repeated.sum())} time(s); first entry kept",
            )
        )
        frames = frames[~repeated]
    keep: list[bool] = []
    needs_resize: list[bool] = []
    for file in frames["file"]:
        checked = check_image(episode_dir / file, f"{rel}/{file}")
        if isinstance(checked, Problem):
            problems.append(checked)
        keep.append(not isinstance(checked, Problem))
        needs_resize.append(checked != size)
    listed = set(frames["file"])
    unlisted = sorted(
        f"frames/{path.name}"
        for path in (episode_dir / "frames").glob("*")
        if f"frames/{path.name}" not in listed
    )
    if unlisted:
        problems.append(
            Problem(
                f"{rel}/frames",
                f"{len(unlisted)} file(s) not listed in frames.jsonl, ignored (a crash leaves at "
                f"most one): {_examples(unlisted)}",
            )
        )
    return frames.assign(needs_resize=needs_resize)[keep]


def process_episode(
    root: Path, episode_dir: Path, config: PrepareConfig, problems: list[Problem]
) -> EpisodeResult | None:
    """Read, check and synchronise one episode; None if nothing in it can be labelled."""
    rel = episode_dir.relative_to(root).as_posix()
    try:
        meta = json.loads((episode_dir / "meta.json").read_text())
    except (OSError, json.JSONDecodeError) as error:
        problems.append(Problem(f"{rel}/meta.json", f"is unreadable ({error}); {SKIP_HINT}"))
        return None
    complete = meta.get("complete") is True
    if not complete:
        problems.append(
            Problem(
                f"{rel}/meta.json",
                "complete=false: the recorder never closed (crashed or killed); using the "
                "frames its logs list",
            )
        )
    skipped = meta.get("skipped_messages") or {}
    if skipped.get("count"):
        problems.append(
            Problem(
                f"{rel}/meta.json",
                f"{skipped['count']} bad message(s) skipped by import-bag: "
                + _examples(list(skipped.get("examples", [])))
                + (" ..." if skipped["count"] > len(skipped.get("examples", [])) else ""),
            )
        )
    frames, commands = read_streams(episode_dir, rel, complete, problems)
    if frames.empty:
        problems.append(Problem(rel, f"empty episode: no frames listed; {SKIP_HINT}"))
        return None
    if commands.empty:
        problems.append(
            Problem(rel, f"no commands recorded, frames cannot be labelled; {SKIP_HINT}")
        )
        return None
    check_stamps(frames["stamp_ns"], f"{rel}/frames.jsonl", "frame", problems)
    check_stamps(commands["stamp_ns"], f"{rel}/commands.jsonl", "command", problems)
    frames = check_frames(episode_dir, rel, frames, config.frame_shape, problems)
    labelled = label_commands(
        commands,
        round(config.command_timeout_ms * 1e6),
        config.chunk_horizon_s,
        config.plan_actions,
    )
    invalid = labelled["label_error"].dropna().tolist()
    if invalid:
        problems.append(
            Problem(
                f"{rel}/commands.jsonl",
                f"{len(invalid)} command(s) beyond the safety limits; their frames are left "
                f"unlabelled: {_examples(invalid)}",
            )
        )
    joined, sync = match_frames(
        frames, labelled, round(config.tolerance_ms * 1e6), round(config.lookahead_s * 1e9)
    )
    samples = joined[joined["action"].notna()].rename(columns={"index": "frame_index"})
    if samples.empty:
        problems.append(
            Problem(rel, f"no frame has a command within {config.tolerance_ms} ms; {SKIP_HINT}")
        )
        return None
    return EpisodeResult(episode_dir.name, meta, samples, sync)


def write_resized(source: Path, target: Path, size: tuple[int, int]) -> None:
    """Write a resized copy of ``source`` at ``target`` (temp name, then rename)."""
    with Image.open(source) as image:
        pixels = resize(np.asarray(image.convert("RGB")), size)
    target.parent.mkdir(exist_ok=True)
    tmp = target.with_name(f".{target.name}.tmp")
    Image.fromarray(pixels).save(tmp, format="PNG", compress_level=PNG_COMPRESS_LEVEL)
    os.replace(tmp, target)


def write_episode(
    root: Path, result: EpisodeResult, split: str, size: tuple[int, int]
) -> pd.DataFrame:
    """Write labels/*.json (and resized copies) for one episode; return its samples rows."""
    episode_dir = root / "episodes" / result.name
    rel = f"episodes/{result.name}"
    resized_dir = f"frames_{size[0]}x{size[1]}"
    labels_dir = episode_dir / "labels"
    shutil.rmtree(labels_dir, ignore_errors=True)
    labels_dir.mkdir()
    searched_until_ns = round(float(result.meta.get("searched_until_s") or 0.0) * 1e9)
    rows = []
    for sample in result.samples.itertuples(index=False):
        name = Path(sample.file).name
        image = f"{rel}/{sample.file}"
        if sample.needs_resize:
            write_resized(episode_dir / sample.file, episode_dir / resized_dir / name, size)
            image = f"{rel}/{resized_dir}/{name}"
        row = {
            "episode": result.name,
            "frame_index": int(sample.frame_index),
            "image": image,
            "source_image": f"{rel}/{sample.file}",
            "stamp_ns": int(sample.stamp_ns),
            "command_stamp_ns": int(sample.command_stamp_ns),
            "linear": float(sample.linear),
            "angular": float(sample.angular),
            "action": sample.action,
            "verb": sample.verb,
            "speed": float(sample.speed),
            "duration_s": float(sample.duration_s),
            "split": split,
            "instruction": str(result.meta.get("instruction", "")),
            "search": bool(sample.command_stamp_ns < searched_until_ns),
        }
        label = {
            key: row[key]
            for key in ("image", "stamp_ns", "linear", "angular", "action", "command_stamp_ns")
        }
        label["timestamp"] = row["stamp_ns"] / 1e9
        # Derived files: a crash mid-prepare is fixed by rerunning it (manifest.json is last).
        (labels_dir / f"{int(sample.frame_index):06d}.json").write_text(json.dumps(label) + "\n")
        rows.append(row)
    return pd.DataFrame(rows)


def prepare_dataset(
    root: Path, config: PrepareConfig = PrepareConfig(), strict: bool = False
) -> PrepareReport:
    """Label, check, split and index every episode under ``root/episodes``.

    Writes ``labels/*.json`` per episode, ``samples.parquet`` and ``manifest.json``.
    """
    root = Path(root)
    episode_dirs = sorted(path for path in (root / "episodes").glob("episode_*") if path.is_dir())
    if not episode_dirs:
        raise DatasetError(f"no episode_* directories under {root / 'episodes'}; record some first")
    problems: list[Problem] = []
    results = [process_episode(root, path, config, problems) for path in episode_dirs]
    usable = [result for result in results if result is not None]
    if strict and problems:
        listing = "\n".join(f"  {problem}" for problem in problems)
        raise DatasetError(
            f"{len(problems)} problem(s) in {root}:\n{listing}\n"
            "fix them, or run prepare without --strict to skip the affected files"
        )
    if not usable:
        listing = "\n".join(f"  {problem}" for problem in problems)
        raise DatasetError(f"no usable episode in {root}:\n{listing}")
    fixed = {r.name: r.meta["split"] for r in usable if r.meta.get("split") in ("train", "val")}
    split = split_episodes(
        [r.name for r in usable if r.name not in fixed], config.val_fraction, config.split_seed
    )
    for part in split:
        split[part] = sorted(split[part] + [name for name, side in fixed.items() if side == part])
    side = {name: part for part, names in split.items() for name in names}
    samples = pd.concat(
        [write_episode(root, r, side[r.name], config.frame_shape) for r in usable],
        ignore_index=True,
    )
    if not samples["search"].any():  # the operator never searched: the columns as they were
        samples = samples.drop(columns="search")
    tmp = root / ".samples.parquet.tmp"
    samples.to_parquet(tmp, index=False)
    os.replace(tmp, root / "samples.parquet")
    report = PrepareReport(
        root=root,
        episodes=len(episode_dirs),
        usable_episodes=len(usable),
        sync=SyncReport.total([r.sync for r in usable]),
        resized=int((samples["image"] != samples["source_image"]).sum()),
        split_episodes={part: len(names) for part, names in split.items()},
        split_samples={part: int((samples["split"] == part).sum()) for part in split},
        problems=tuple(problems),
    )
    write_manifest(root, config, split, report, usable)
    return report


def write_manifest(
    root: Path,
    config: PrepareConfig,
    split: dict[str, list[str]],
    report: PrepareReport,
    usable: list[EpisodeResult],
) -> None:
    """``manifest.json``: config, split, preprocessing, counts, problems, samples checksum."""
    digest = hashlib.sha256((root / "samples.parquet").read_bytes()).hexdigest()
    counts = {
        key: value for key, value in asdict(report).items() if key not in ("root", "problems")
    }
    manifest = {
        "format_version": FORMAT_VERSION,
        "config": asdict(config),
        "split": {
            "seed": config.split_seed,
            "val_fraction": config.val_fraction,
            **split,
            "fixed_by_source": sorted(
                r.name for r in usable if r.meta.get("split") in ("train", "val")
            ),
        },
        "preprocess": {
            "frame_shape": list(config.frame_shape),
            "normalised_by": "the model's image processor (image_mean, image_std in its "
            "processor_config.json), in training and at inference",
            "online": "random_hflip with action mirroring, per epoch",
        },
        "counts": counts,
        "episodes": {
            r.name: {**asdict(r.sync), "complete": r.meta.get("complete") is True} for r in usable
        },
        "problems": [{"file": p.file, "problem": p.message} for p in report.problems],
        "samples_sha256": digest,
    }
    write_json_atomic(root / "manifest.json", manifest)
