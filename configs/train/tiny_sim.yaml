# The embedded default: the offline tiny SmolVLM base, pre-trained on simulator captions,
# LoRA-fine-tuned on the default simulated teleop dataset (recorded when missing).
base: tiny
dataset: runs/data/sim_default
out: runs/train/tiny_sim
lora: {r: 8, alpha: 8, dropout: 0.1, target_modules: [q_proj, k_proj, v_proj, o_proj, gate_proj]}
optim: {epochs: 2.0, batch_size: 16, lr: 0.002}
hflip_prob: 0.5
