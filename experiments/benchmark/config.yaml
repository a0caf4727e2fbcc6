# The benchmark's reported figures: each policy on the test split, beside the baselines of the
# same episodes (run once, shared by every row). Each entry is `litevla eval suite`'s settings.
split: test
workers: 2
policies:
  default-torch:            # the default policy (make train), merged fp32 checkpoint
    policy: runs/train/tiny_sim/merged
    backend: torch
  default-gguf:             # its GGUF export (make demo, or litevla export-gguf)
    policy: runs/edge/tiny_sim
    backend: gguf
  instruction-torch:        # the tiny policy on the benchmark's families (litevla train --recipe instruction)
    policy: runs/train/tiny_suite/merged
    backend: torch
