"""LiteVLA prints no warning a user cannot act on."""

import subprocess
import sys


def test_importing_peft_after_litevla_prints_no_kernels_hub_warning():
    # bitsandbytes (imported by peft) warns about the Hub `kernels` package on AVX512-BF16 CPUs
    script = "import litevla, peft, bitsandbytes"
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "kernels-community" not in result.stderr
