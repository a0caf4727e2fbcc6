# The embedded default recipe (tiny_sim.yaml) on the instruction-conditioned task of
# smollm2_sim.yaml: the baseline the SmolLM2 policy is measured beside.
base: tiny
dataset: runs/data/sim_colours
out: runs/train/tiny_sim_colours
lora:
  {r: 8, alpha: 8, dropout: 0.1, target_modules: [q_proj, k_proj, v_proj, o_proj, gate_proj],
   vision_tower: full}
optim: {epochs: 6.0, batch_size: 16, lr: 0.001}
hflip_prob: 0.5
