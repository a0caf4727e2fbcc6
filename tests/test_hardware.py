"""What a figure says about the machine it was measured on."""

from litevla.hardware import cpu_flags


def test_cpu_flags_names_the_matmul_flags_present_in_their_order(tmp_path):
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("model name\t: X\nflags\t\t: fpu amx_int8 sse avx512_bf16 avx2 avx512f\n")
    assert cpu_flags(cpuinfo) == "avx2 avx512f avx512_bf16 amx_int8"
    assert cpu_flags(tmp_path / "absent") == "unknown"
