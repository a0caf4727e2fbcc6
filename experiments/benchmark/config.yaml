# The benchmark's reported figures: each policy on the test split, beside the baselines of the
# same episodes (run once, shared by every row). Each entry is `litevla eval suite`'s settings,
# on a shipped checkpoint: a retraining gives other bytes on another kind of CPU.
split: test
workers: 2
policies:
  default-torch:            # the shipped default policy, merged fp32 (make train rebuilds it)
    policy: experiments/checkpoints/default
    backend: torch
  default-gguf:             # its shipped GGUF export (litevla export-gguf)
    policy: experiments/checkpoints/default-gguf
    backend: gguf
  default-gguf-q8_0:        # its decoder at Q8_0 (chosen on dev: experiments/table1/gguf_parts.py)
    policy: experiments/checkpoints/default-gguf-q8_0
    backend: gguf
  instruction-torch:        # the shipped tiny policy on the families (litevla train --recipe instruction)
    policy: experiments/checkpoints/instruction
    backend: torch
  default-int8-openvino:    # the default policy on the backend recommended for this CPU (Table 1)
    policy: experiments/checkpoints/default
    backend: torch-int8-openvino
