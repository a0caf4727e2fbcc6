"""What a figure says about the machine it was measured on."""

from litevla.hardware import cpu_flags, cpu_name, openvino_kernels


def test_cpu_flags_names_the_matmul_flags_present_in_their_order(tmp_path):
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("model name\t: X\nflags\t\t: fpu amx_int8 sse avx512_bf16 avx2 avx512f\n")
    assert cpu_flags(cpuinfo) == "avx2 avx512f avx512_bf16 amx_int8"
    assert cpu_flags(tmp_path / "absent") == "unknown"


def test_cpu_name_reads_the_model_line_and_falls_back_without_one(tmp_path):
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("processor\t: 0\nmodel name\t: AMD EPYC\nflags\t\t: avx2\n")
    assert cpu_name(cpuinfo) == "AMD EPYC"
    assert cpu_name(tmp_path / "absent")  # the platform's name instead


def test_openvino_kernels_name_the_release_and_fp32_at_least():
    import openvino as ov

    text = openvino_kernels()
    assert text.startswith(f"OpenVINO {ov.__version__.split('-')[0]}, CPU plugin ")
    assert "FP32" in text.split("CPU plugin ")[1].split()
