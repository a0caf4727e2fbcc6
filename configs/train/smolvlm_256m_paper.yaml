# The paper's setting: SmolVLM-256M-Instruct + LoRA (r=8, alpha=8, dropout 0.1 on
# q/k/v/o/gate), 224-px frames, about two epochs on a CPU. Needs the real weights: pass a hub
# id where the hub is reachable, or a folder downloaded with
#   hf download HuggingFaceTB/SmolVLM-256M-Instruct --local-dir models/smolvlm-256m
# The processor upsamples frames to its 512-px input (64 image tokens).
base: HuggingFaceTB/SmolVLM-256M-Instruct
dataset: runs/data/sim_default
out: runs/train/smolvlm_256m
lora:
  {r: 8, alpha: 8, dropout: 0.1, target_modules: [q_proj, k_proj, v_proj, o_proj, gate_proj],
   vision_tower: lora}
optim: {epochs: 2.0, batch_size: 4, lr: 0.0002, warmup_steps: 50}
hflip_prob: 0.5
eval_batch_size: 8
