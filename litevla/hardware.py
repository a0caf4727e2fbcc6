"""Where a figure was measured: the machine, named by one id in model cards and experiments,
and the commit of the code that measured it."""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path

CPUINFO = Path("/proc/cpuinfo")
MATMUL_FLAGS = ("avx2", "avx512f", "avx512_vnni", "avx512_bf16", "amx_bf16", "amx_int8")
"""The CPU flags that decide which matmul kernels torch and llama.cpp can use."""


def _cpuinfo_field(name: str, cpuinfo: Path) -> str | None:
    """The value of the first ``name`` line of ``cpuinfo``; None where it is absent."""
    try:
        for line in cpuinfo.read_text().splitlines():
            if line.startswith(name):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def cpu_name(cpuinfo: Path = CPUINFO) -> str:
    """The CPU model as the kernel reports it, for stating where a number was measured."""
    return _cpuinfo_field("model name", cpuinfo) or platform.processor() or platform.machine()


def cpu_flags(cpuinfo: Path = CPUINFO) -> str:
    """Which of :data:`MATMUL_FLAGS` this CPU has ("avx2 avx512f ..."), or "unknown"."""
    flags = _cpuinfo_field("flags", cpuinfo)
    if flags is None:
        return "unknown"
    present = set(flags.split())
    return " ".join(flag for flag in MATMUL_FLAGS if flag in present)


def torch_kernels() -> str:
    """The vectorised code path torch's CPU kernels dispatch to here, and the CPU's flags."""
    import torch

    return f"ATen {torch.backends.cpu.get_cpu_capability()}; CPU flags {cpu_flags()}"


def openvino_kernels() -> str:
    """The OpenVINO release and the precisions its CPU plugin computes in here."""
    import openvino as ov

    capabilities = ov.Core().get_property("CPU", "OPTIMIZATION_CAPABILITIES")
    precisions = " ".join(c for c in capabilities if c in ("FP32", "BF16", "FP16", "INT8"))
    return f"OpenVINO {ov.__version__.split('-')[0]}, CPU plugin {precisions}"


def host_id(cpuinfo: Path = CPUINFO) -> str:
    """The one name of this machine in every result: CPU model, its matmul flags, cores."""
    return (
        f"{cpu_name(cpuinfo)} ({cpu_flags(cpuinfo) or 'no matmul flags'}; {os.cpu_count()} cores)"
    )


def environment(packages: tuple[str, ...] = ()) -> dict[str, object]:
    """Where and when a result was measured: the host by its one id, the UTC minute and the
    versions of ``packages`` (installed distributions)."""
    from datetime import UTC, datetime
    from importlib.metadata import version

    return {
        "host": host_id(),
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "versions": {package: version(package) for package in packages},
    }


def git_revision() -> str:
    """The checkout's commit, with ``-dirty`` when files differ from it; "unknown" outside git."""
    try:
        revision = subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain"], capture_output=True, text=True)
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return revision + ("-dirty" if dirty.stdout.strip() else "")
