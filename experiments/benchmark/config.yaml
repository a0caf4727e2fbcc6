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
  # Moving while reasoning (paper/CLAIMS.md): the shipped plan policy under its policy.json's
  # latency_aware, each answer arriving latency_s sim seconds after its frame, beside the
  # baselines under latency_aware; 11 s is the paper's Pi 4. No swap control: it tests the
  # instruction, not the executor.
  plan-0s:                  # at once, each plan executed in full: latency_aware would query
    policy: experiments/checkpoints/plan  # on every frame, ~40 s a run here (3 h for 400)
    backend: torch
    execution: stop_and_wait
    swap_control: false
  plan-1s:
    policy: experiments/checkpoints/plan
    backend: torch
    latency_s: [1.0]
    swap_control: false
  plan-2.5s:
    policy: experiments/checkpoints/plan
    backend: torch
    latency_s: [2.5]
    swap_control: false
  plan-11s:
    policy: experiments/checkpoints/plan
    backend: torch
    latency_s: [11.0]
    swap_control: false
