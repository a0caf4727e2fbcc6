"""LiteVLA: vision-language-action control for CPU-bound edge robots.

The core package imports without ROS 2, llama-cpp or a display; heavy backends are
imported inside the functions that use them.
"""

import logging

__version__ = "0.1.0"


def _drop_kernels_hub_warning(record: logging.LogRecord) -> bool:
    """On AVX512-BF16 CPUs, importing bitsandbytes (peft does) tries to fetch a 4-bit GEMM
    kernel from the Hugging Face Hub through the optional ``kernels`` package and warns when it
    is missing. LiteVLA never loads code from the Hub and measures bitsandbytes' own CPU kernel,
    which it then uses, so the warning names nothing a user should do."""
    return "kernels-community" not in record.getMessage()


logging.getLogger("bitsandbytes.backends.cpu.ops").addFilter(_drop_kernels_hub_warning)
