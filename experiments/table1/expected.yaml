# The paper's Table 1 (Raspberry Pi 4 CPU) and the claims drawn from it. Units: seconds.
rows:
  - {row: "SmolVLM-256 (baseline)", precision: FP32, backend: torch, latency_s: 11, note: Baseline}
  - {row: "LiteVLA", precision: FP32, backend: torch, latency_s: 1080, note: Unquantized}
  - {row: "LiteVLA (Hybrid)", precision: "4b + FP32", backend: bnb-hybrid, latency_s: 120, note: "Stable; 9x faster"}
  - {row: "LiteVLA (NF4)", precision: 4b, backend: bnb-nf4, latency_s: 90, note: Unstable output}
claims:
  hybrid_speedup: {expected: 9.0, tolerance_factor: 2.0, text: "hybrid NF4 is ~9x faster than LiteVLA FP32"}
  nf4_fastest: {expected: true, text: "full NF4 is the fastest of the paper's rows"}
  hybrid_memory_saving: {expected: 0.75, tolerance: 0.05, text: "NF4 + FP32 head uses ~75% less weight memory than FP32"}
  nf4_unstable: {expected: true, min_gap: 0.05, text: "full NF4 gives unstable actions where hybrid is stable (agreement gap >= 5 points or more parse failures)"}
# The project's bars (not the paper's) for the backend recommended for the CPU that ran it
# (litevla.runtime.config.recommended_backend), fp32 as reference.
deployment:
  min_speedup: 2.0
  max_size_ratio: 0.25
  max_peak_rss_ratio: 0.40
  min_agreement: 0.98
  gguf_max_vs_fastest_torch: 1.2
  small_image_max_s: 0.2  # seconds per query at config.yaml's small_image size
