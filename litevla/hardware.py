"""The machine a figure was measured on, named the same way in model cards and experiments."""

from __future__ import annotations

import platform
from pathlib import Path


def cpu_name() -> str:
    """The CPU model as the kernel reports it, for stating where a number was measured."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


MATMUL_FLAGS = ("avx2", "avx512f", "avx512_vnni", "avx512_bf16", "amx_bf16", "amx_int8")
"""The CPU flags that decide which matmul kernels torch and llama.cpp can use."""


def cpu_flags(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    """Which of :data:`MATMUL_FLAGS` this CPU has ("avx2 avx512f ..."), or "unknown"."""
    try:
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("flags"):
                present = set(line.split(":", 1)[1].split())
                return " ".join(flag for flag in MATMUL_FLAGS if flag in present)
    except OSError:
        pass
    return "unknown"


def torch_kernels() -> str:
    """The vectorised code path torch's CPU kernels dispatch to here, and the CPU's flags."""
    import torch

    return f"ATen {torch.backends.cpu.get_cpu_capability()}; CPU flags {cpu_flags()}"
