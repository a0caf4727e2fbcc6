# The embedded default: the offline tiny SmolVLM base, pre-trained on simulator captions,
# LoRA-fine-tuned on the default simulated teleop dataset (recorded when missing). Four
# epochs at lr 3e-3: the paper's two epochs suit a pretrained SmolVLM, and the tiny base
# from scratch needs more (78.8% exact-match after 4 epochs, 62.5% after 2, same data).
base: tiny
dataset: runs/data/sim_default
out: runs/train/tiny_sim
lora: {r: 8, alpha: 8, dropout: 0.1, target_modules: [q_proj, k_proj, v_proj, o_proj, gate_proj]}
optim: {epochs: 4.0, batch_size: 16, lr: 0.003}
hflip_prob: 0.5
