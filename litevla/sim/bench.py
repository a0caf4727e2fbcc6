"""Print how fast the simulator records: frames/s end to end, physics ticks/s, render ms/frame.

Run with ``litevla sim bench [--episodes N --repeats R --size PX]``. Each number is the min
and median over repeats, since a shared machine makes single timings noisy.
"""

import argparse
import os
import statistics
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from litevla.data.transforms import FRAME_SHAPE
from litevla.sim.record import RecordConfig, record_dataset
from litevla.sim.robot import TurtleBotSim
from litevla.sim.world import SimConfig


def _spread(values: list[float]) -> str:
    return f"min {min(values):.2f}  median {statistics.median(values):.2f}"


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=4, help="episodes per recording repeat")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument(
        "--size", type=int, default=FRAME_SHAPE[0], help="square image size in pixels"
    )
    args = parser.parse_args(argv)
    sim_config = SimConfig(image_height=args.size, image_width=args.size)
    config = RecordConfig(sim=sim_config, show_progress=False)

    print(
        f"cpus {os.cpu_count()}  MUJOCO_GL={os.environ.get('MUJOCO_GL')}  "
        f"LP_NUM_THREADS={os.environ.get('LP_NUM_THREADS', 'unset')}  image {args.size}px"
    )
    fps = []
    for repeat in range(args.repeats):
        with tempfile.TemporaryDirectory() as out:
            summary = record_dataset(Path(out), args.episodes, seed=repeat * 1000, config=config)
        fps.append(summary.frames_per_second)
    print(f"record (render + PNG write + physics) frames/s: {_spread(fps)}")

    ticks, render_ms = [], []
    with TurtleBotSim(0, sim_config) as sim:
        sim.render()  # the first frame pays for the GL context
        for _ in range(args.repeats):
            start = time.perf_counter()
            sim.step(0.0, 0.5, 2.0)
            ticks.append(round(2.0 / sim_config.timestep_s) / (time.perf_counter() - start))
            for _ in range(20):
                start = time.perf_counter()
                sim.render()
                render_ms.append((time.perf_counter() - start) * 1e3)
    print(f"physics ticks/s ({sim_config.timestep_s * 1e3:g} ms steps): {_spread(ticks)}")
    print(f"render ms/frame: {_spread(render_ms)}")


if __name__ == "__main__":
    main()
