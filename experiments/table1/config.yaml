# Table 1 of the paper, re-measured here: `make reproduce-table1`.
latency:            # SmolVLM-256M with SmolLM2-135M-Instruct's released weights, tower random
  arch: smolvlm-256m-smollm2
  image_side_px: 0     # the architecture's own 512 px (64 image tokens), as SmolVLM-256M ships
  threads: 2
  warmup: 2
  repeats: 5
  runs: 3           # child processes per backend, interleaved; a row is the median of their medians
  backends: [torch, bnb-hybrid, bnb-nf4, gguf, torch-bf16, torch-int8, torch-int8-openvino]
  mmproj_type: auto # the GGUF tower chosen for this CPU: bf16 with bf16 dot products, else f16
stability:          # the trained tiny policy: agreement with fp32, parse failures without grammar
  checkpoint: experiments/checkpoints/default   # the shipped default policy: no training needed
  dataset: runs/data/sim_default
  frames: 200
  threads: 2
  warmup: 1
  repeats: 3
  backends: [torch, bnb-hybrid, bnb-nf4, gguf, torch-bf16, torch-int8, torch-int8-openvino]
  mmproj_type: auto
small_image:        # the same model saved for 256 px frames (16 image tokens): the project's bar
  arch: smolvlm-256m-smollm2
  image_side_px: 256
  threads: 2
  warmup: 2
  repeats: 5
  runs: 3
  backends: [torch, gguf, torch-int8, torch-int8-openvino]
  mmproj_type: auto
