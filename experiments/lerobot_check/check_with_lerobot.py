"""Read LiteVLA's LeRobot exports with lerobot's own dataset code, and write one with it.

Runs in a throwaway venv with lerobot 0.4.4 (see README.md beside this file), not in the
project's: lerobot pins torch < 2.11 and the project pins 2.13.

    python check_with_lerobot.py read EXPORT [EXPORT ...]   # LeRobotDataset opens each export
    python check_with_lerobot.py write OUT [--video]        # LeRobotDataset.create writes one

``read`` loads each folder as ``LeRobotDataset(root=...)``: metadata, tasks, episodes, stats and
the frames table, and for image exports every item through ``__getitem__`` with an action chunk
(``delta_timestamps``). Video items would decode through torchcodec or torchvision, neither of
which loads beside a CPU-only torch from PyPI, so for video exports the mp4 is probed with
lerobot's ``get_video_info`` and decoded with PyAV, and every episode's frames are counted.
``write`` records a small LeKiwi-style base dataset (``x.vel`` m/s, ``theta.vel`` deg/s, one
camera) for ``litevla data import-lerobot`` to read.

PyPI's torchvision wheels are CUDA builds that do not load beside torch's CPU wheel; lerobot's
dataset code uses torchvision only for ``transforms.ToTensor`` (and video decoding), so a
stand-in module with that one class (HWC uint8 -> CHW float in [0, 1]) is installed first.
"""

from __future__ import annotations

import argparse
import importlib.machinery
import sys
import types
from pathlib import Path

import numpy as np
import torch

CAMERA = "observation.images.front"


def install_torchvision_stand_in() -> None:
    class ToTensor:
        def __call__(self, image: object) -> torch.Tensor:
            pixels = np.array(image, dtype=np.float32) / 255.0
            return torch.from_numpy(pixels).permute(2, 0, 1)

    for name in ("torchvision", "torchvision.transforms"):
        module = types.ModuleType(name)
        module.__spec__ = importlib.machinery.ModuleSpec(name, None)
        sys.modules[name] = module
    sys.modules["torchvision"].transforms = sys.modules["torchvision.transforms"]
    sys.modules["torchvision.transforms"].ToTensor = ToTensor


def read(root: Path) -> None:
    import av
    from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
    from lerobot.datasets.video_utils import get_video_info

    meta = LeRobotDatasetMetadata("local/litevla-export", root=root)
    fps = meta.fps
    video = bool(meta.video_keys)
    chunk = [0.0, 1 / fps, 2 / fps]
    dataset = LeRobotDataset(
        "local/litevla-export", root=root, delta_timestamps=None if video else {"action": chunk}
    )
    lengths = [int(n) for n in dataset.meta.episodes["length"]]
    assert meta.info["codebase_version"] == "v3.0", meta.info["codebase_version"]
    assert len(dataset) == dataset.num_frames == meta.total_frames == sum(lengths)
    assert dataset.num_episodes == meta.total_episodes == len(lengths)
    assert meta.names["action"] == ["x.vel", "theta.vel"], meta.names["action"]
    assert set(meta.stats) >= {"action", CAMERA}, sorted(meta.stats)
    height, width, _ = meta.shapes[CAMERA]
    if not video:
        tasks = set(meta.tasks.index)
        for index in range(len(dataset)):
            item = dataset[index]
            image, action = item[CAMERA], item["action"]
            assert image.shape == (3, height, width) and 0.0 <= image.min() <= image.max() <= 1
            assert action.shape == (3, 2) and action.dtype == torch.float32
            assert item["task"] in tasks
        print(f"  read all {len(dataset)} items through LeRobotDataset.__getitem__")
    else:
        path = root / meta.get_video_file_path(0, CAMERA)
        probed = get_video_info(path)
        assert probed["video.height"] == height and probed["video.width"] == width, probed
        assert probed["video.fps"] == fps, probed
        with av.open(str(path)) as container:
            times = [float(frame.time) for frame in container.decode(video=0)]
        for episode in dataset.meta.episodes:
            start = round(episode[f"videos/{CAMERA}/from_timestamp"] * fps)
            end = round(episode[f"videos/{CAMERA}/to_timestamp"] * fps)
            assert end - start == episode["length"], (start, end, episode["length"])
        assert len(times) == len(dataset), (len(times), len(dataset))
        frame = dataset.hf_dataset[len(dataset) - 1]
        assert frame["frame_index"] == lengths[-1] - 1, frame
        print(
            f"  video: {probed['video.codec']} {width}x{height} at {fps} fps, {len(times)} frames"
        )
    print(
        f"lerobot read {root}: {dataset.num_episodes} episodes, {len(dataset)} frames at {fps} fps,"
        f" splits {meta.info['splits']}, tasks {list(meta.tasks.index)}"
    )


def write(out: Path, video: bool) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = {
        CAMERA: {
            "dtype": "video" if video else "image",
            "shape": (96, 128, 3),
            "names": ["height", "width", "channels"],
        },
        "action": {"dtype": "float32", "shape": (3,), "names": ["x.vel", "y.vel", "theta.vel"]},
    }
    dataset = LeRobotDataset.create(
        "local/lekiwi-style",
        fps=10,
        root=out,
        features=features,
        robot_type="lekiwi",
        use_videos=video,
    )
    rng = np.random.default_rng(0)
    # (x.vel m/s, theta.vel deg/s): forward, a left turn at 0.5 rad/s, a stop.
    commands = [(0.2, 0.0)] * 6 + [(0.0, float(np.degrees(0.5)))] * 6 + [(0.0, 0.0)] * 4
    for episode in range(3):
        for x_mps, theta_degps in commands:
            image = rng.integers(0, 256, (96, 128, 3), dtype=np.uint8)
            action = np.array([x_mps, 0.0, theta_degps], dtype=np.float32)
            dataset.add_frame({CAMERA: image, "action": action, "task": f"route {episode % 2}"})
        dataset.save_episode()
    dataset.finalize()
    print(f"lerobot wrote {out}: 3 episodes, {3 * len(commands)} frames, video={video}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    reading = commands.add_parser("read")
    reading.add_argument("roots", type=Path, nargs="+")
    writing = commands.add_parser("write")
    writing.add_argument("out", type=Path)
    writing.add_argument("--video", action="store_true")
    args = parser.parse_args()
    install_torchvision_stand_in()
    if args.command == "read":
        for root in args.roots:
            read(root)
    else:
        write(args.out, args.video)


if __name__ == "__main__":
    main()
