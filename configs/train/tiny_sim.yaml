# The embedded default: the offline tiny SmolVLM base, pre-trained on simulator captions,
# LoRA-fine-tuned on the default simulated teleop dataset (recorded when missing). The
# adapters are the paper's (r=8, alpha=8, dropout 0.1 on q/k/v/o/gate of the text model);
# the tiny SigLIP tower and connector train in full, since they have no pretrained vision for
# LoRA to adjust. Six epochs at lr 1e-3: the paper's two suit a pretrained SmolVLM, not this base.
base: tiny
dataset: runs/data/sim_default
out: runs/train/tiny_sim
lora:
  {r: 8, alpha: 8, dropout: 0.1, target_modules: [q_proj, k_proj, v_proj, o_proj, gate_proj],
   vision_tower: full}
optim: {epochs: 6.0, batch_size: 16, lr: 0.001}
hflip_prob: 0.5
