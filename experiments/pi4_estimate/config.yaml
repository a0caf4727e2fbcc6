# A Raspberry Pi 4 ESTIMATE from what Table 1 measured here: FLOPs per query and the bytes
# each generated token reads. Every number below is an assumption, not a measurement.
table1_results: experiments/table1/results/results.json
architecture: runs/models/smolvlm-256m-smollm2   # built by Table 1's run
new_tokens: 13            # generated tokens per query, as in Table 1's latency runs
pi4:
  cores: 4                # Cortex-A72 (ARMv8.0-A: NEON, no SDOT/BF16/SVE)
  clock_ghz: 1.5
  sustained_fp32_gflops: 12.0   # 4-core dense FP32 GEMM; HPL-class figure, assumed
  sustained_read_gbs: 4.0       # LPDDR4 streaming read, assumed
# Bytes per weight of each variant's text model and head, as Table 1 stores them.
variants:
  torch:      {text: 4.0,    head: 4.0}      # FP32 everywhere
  bnb-hybrid: {text: 0.5625, head: 4.0}      # NF4 (4.5 bits with block scales), FP32 lm_head
  bnb-nf4:    {text: 0.5625, head: 0.5625}
  gguf:       {text: 0.5625, head: 4.0}      # Q4_0, F32 output tensor (hybrid export)
