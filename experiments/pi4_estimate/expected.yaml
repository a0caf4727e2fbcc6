# The paper's Table 1 latencies on the Raspberry Pi 4 CPU (seconds per query).
rows:
  torch: 11        # SmolVLM-256 FP32 baseline (the paper also lists 1080 s for FP32 LiteVLA)
  bnb-hybrid: 120
  bnb-nf4: 90
