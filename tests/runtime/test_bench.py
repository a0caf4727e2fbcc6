"""The latency benchmark's FLOP count matches what a real forward pass multiplies."""

import pytest
import torch

from litevla.model.prompt import DEFAULT_INSTRUCTION, action_question, generation_prompt
from litevla.runtime.bench import query_flops

from ..overfit import scene


def test_query_flops_counts_every_linear_of_a_forward_pass(tiny_policy):
    from litevla.model.loading import load_model

    model, processor = load_model(tiny_policy)
    counted = {"lm_head": 0, "rest": 0}

    def count(module, inputs, output):
        key = "lm_head" if module is model.lm_head else "rest"
        counted[key] += 2 * module.in_features * module.out_features * output.shape[0]

    for module in model.modules():
        if isinstance(module, torch.nn.Linear):
            module.register_forward_hook(lambda m, i, o: count(m, i, o.reshape(-1, o.shape[-1])))
    prompt = generation_prompt(processor, action_question(DEFAULT_INSTRUCTION))
    inputs = processor(text=[prompt], images=[[scene("red")]], return_tensors="pt")
    with torch.no_grad():
        model(**inputs)
    positions = inputs["input_ids"].shape[1]
    lm_head_per_position = counted["lm_head"] / positions
    expected = counted["rest"] + lm_head_per_position  # one position's logits, no answer yet
    assert query_flops(tiny_policy, 224, positions, 0) == expected
    assert query_flops(tiny_policy, 112, positions, 0) < expected


def test_the_hybrid_and_the_full_gguf_are_exported_to_folders_of_their_own(tmp_path, monkeypatch):
    from litevla.edge.export import ExportConfig
    from litevla.runtime import bench

    checkpoint = tmp_path / "merged"
    checkpoint.mkdir()
    (checkpoint / "model.safetensors").write_bytes(b"")
    exported = []

    def export(source, target, config):
        exported.append((target.name, config.hybrid))
        target.mkdir(parents=True)
        (target / "export.json").write_text("{}")

    monkeypatch.setattr(bench, "export_gguf", export)
    folders = [
        bench._prepare(checkpoint, ["torch", "gguf"], tmp_path / "work", ExportConfig(hybrid=h))
        for h in (True, False, True)
    ]
    assert exported == [("gguf-Q4_0-mmproj-f16", True), ("gguf-Q4_0-full-mmproj-f16", False)]
    assert folders[0]["gguf"] == folders[2]["gguf"] != folders[1]["gguf"]
    assert folders[0]["torch"] == checkpoint


def test_another_image_size_is_timed_on_a_copy_saved_for_it(tiny_policy, tmp_path):
    import json

    from litevla.model.loading import saved_image_side
    from litevla.runtime import bench

    target = bench._at_size(tiny_policy, 160, tmp_path / "merged-160px")
    config = json.loads((target / "config.json").read_text())
    assert config["vision_config"]["image_size"] == saved_image_side(target) == 160
    written = (target / "model.safetensors").stat().st_mtime
    assert bench._at_size(tiny_policy, 160, target) == target  # made once
    assert (target / "model.safetensors").stat().st_mtime == written


def test_the_llama_cpp_kernels_are_read_from_its_own_system_info(monkeypatch):
    import llama_cpp

    from litevla.runtime import bench

    info = (
        b"CPU : SSE3 = 1 | AVX2 = 1 | AVX512 = 1 | AVX512_VNNI = 0 | AMX_INT8 = 0 | OPENMP = 1 | "
    )
    monkeypatch.setattr(llama_cpp, "llama_print_system_info", lambda: info)
    assert bench.llama_cpp_kernels() == "SSE3 AVX2 AVX512 OPENMP"


def test_the_plan_length_is_the_policys_unless_given_and_never_contradicts_it(tmp_path):
    from litevla.policy_spec import PolicyFileError, PolicySpec, write_policy_spec
    from litevla.runtime.bench import BenchConfig, plan_length

    assert plan_length(BenchConfig(), tmp_path) == 1, "random weights: one action"
    assert plan_length(BenchConfig(max_actions=3), tmp_path) == 3
    spec = PolicySpec(2, 3.0, 0.0, 224, "{instruction}", "latency_aware")
    write_policy_spec(tmp_path, spec)
    assert plan_length(BenchConfig(), tmp_path) == 2
    assert plan_length(BenchConfig(max_actions=2), tmp_path) == 2
    with pytest.raises(PolicyFileError, match="max_actions=1 contradicts"):
        plan_length(BenchConfig(max_actions=1), tmp_path)


def test_the_backend_and_the_gguf_tower_are_chosen_by_the_cpus_bf16_support():
    from litevla.runtime.config import recommended_backend

    amx = recommended_backend("avx2 avx512f avx512_vnni avx512_bf16 amx_bf16 amx_int8")
    assert (amx.backend, amx.mmproj_type) == ("torch-int8-openvino", "bf16")
    assert "amx_bf16 avx512_bf16" in amx.why
    for flags in ("avx2", "avx2 avx512f avx512_vnni", "unknown", ""):
        choice = recommended_backend(flags)
        assert (choice.backend, choice.mmproj_type) == ("gguf", "f16"), flags
        assert "no bf16 dot products" in choice.why


def test_the_int8_backends_compute_in_bf16_only_where_the_cpu_has_bf16_dot_products():
    from litevla.runtime.config import int8_compute

    assert int8_compute("avx2 avx512f avx512_vnni avx512_bf16") == "bf16"
    assert int8_compute("avx2 amx_bf16 amx_int8") == "bf16"
    for flags in ("avx2", "avx2 avx512f avx512_vnni", "unknown", ""):
        assert int8_compute(flags) == "fp32", flags
    assert int8_compute("avx2", "bf16") == "bf16"  # asked for by hand, to measure the emulation


def _run(totals, weight_bytes=1000, peak=100.0, answers=("forward_0.2_0.5s",)):
    timings = [dict.fromkeys(("preprocess", "vision", "prefill", "decode"), t / 4) for t in totals]
    return {
        "timings": [{**t, "total": total} for t, total in zip(timings, totals, strict=True)],
        "weight_bytes": weight_bytes,
        "rss_mb": peak / 2,
        "peak_rss_mb": peak,
        "answers": list(answers),
        "raw_parsed": [],
    }


def test_a_row_is_the_median_of_its_runs_medians_and_keeps_their_spread():
    from litevla.runtime.bench import _summary

    torch_runs = [_run([2.0, 2.2, 2.1]), _run([3.0, 3.0, 3.1]), _run([2.0, 1.9, 2.0])]
    other = [_run([1.0, 1.2], 250, 80.0), _run([0.9, 1.0], 250, 120.0), _run([5.0, 5.0], 250)]
    row = _summary("gguf", other, torch_runs)
    assert row["run_medians_s"] == [1.1, 0.95, 5.0]
    assert row["median_s"] == 1.1  # one slow run moves the spread, not the median
    assert row["speedup"] == 2.1 / 1.1
    assert row["size_ratio"] == 0.25
    assert row["peak_rss_mb"] == 120.0  # the largest of the runs
    assert row["agreement"] == 1.0
    assert _summary("torch", torch_runs, None)["median_s"] == 2.1


def test_saved_frames_come_back_with_their_instructions_in_order(tmp_path):
    import numpy as np

    from litevla.runtime.bench import _inputs, load_frames, save_frames

    rng = np.random.default_rng(0)
    frames = [(rng.integers(0, 256, (8, 8, 3), dtype=np.uint8), f"go to {c}") for c in "abc"]
    path = save_frames(tmp_path / "frames.npz", frames)
    loaded = load_frames(path, 2)
    assert [i for _, i in loaded] == ["go to a", "go to b"]
    assert all(np.array_equal(a, b) for (a, _), (b, _) in zip(loaded, frames, strict=False))
    assert len(_inputs(None, path, 200, 8)) == 3, "a frames file wins over the random frame"
