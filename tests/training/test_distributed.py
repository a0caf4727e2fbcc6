"""Two CPU processes under torchrun: they share each batch and end with one model."""

import os
import socket
import subprocess
import sys
from pathlib import Path

import torch

import litevla

SCRIPT = Path(__file__).with_name("distributed_fit.py")


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_two_processes_start_apart_and_end_with_the_same_trained_weights(
    sim_dataset, tiny_base, tmp_path: Path
) -> None:
    # torchrun starts the processes (accelerate launch hands CPU processes to mpirun instead)
    launch = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--nproc_per_node=2",
        "--master_addr=127.0.0.1",
        f"--master_port={_free_port()}",
    ]
    # gloo on loopback only (nothing may leave this machine), and this checkout's litevla
    source = str(Path(litevla.__file__).parents[1])
    env = os.environ | {"GLOO_SOCKET_IFNAME": "lo", "OMP_NUM_THREADS": "1", "PYTHONPATH": source}
    result = subprocess.run(
        [*launch, str(SCRIPT), str(tiny_base), str(sim_dataset), str(tmp_path)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    ranks = [torch.load(tmp_path / f"rank{r}.pt") for r in (0, 1)]
    names = [name for name in ranks[0]["before"] if "lora_A" in name]
    assert names
    assert any(not torch.equal(ranks[0]["before"][n], ranks[1]["before"][n]) for n in names)
    for name, value in ranks[0]["after"].items():
        assert torch.equal(value, ranks[1]["after"][name]), name
    assert any(not torch.equal(ranks[0]["after"][n], ranks[0]["before"][n]) for n in names)
