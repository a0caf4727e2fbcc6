# The paper's scale of language model: SmolLM2-135M-Instruct's released weights (after Q4_1
# quantization, dequantized; SmolVLM-256M's language model) behind the tiny base's tower,
# pre-trained here on simulator captions (SmolVLM's own 93 M-parameter tower cannot be
# pre-trained on a CPU). The paper's adapters on the language model; the tower and the new
# connector train in full, and so do the rows of SmolVLM's tokens added to SmolLM2's vocabulary
# (<end_of_utterance> among them). Instruction-conditioned: the target is any of the four
# colours and the instruction names it (`make train-smollm2` records that dataset first).
base: smollm2-sim
dataset: runs/data/sim_colours
out: runs/train/smollm2_sim
lora:
  {r: 8, alpha: 8, dropout: 0.1, target_modules: [q_proj, k_proj, v_proj, o_proj, gate_proj],
   vision_tower: full, train_added_tokens: true}
optim: {epochs: 2.0, batch_size: 8, lr: 0.0005, warmup_steps: 50, bf16_autocast: true}
hflip_prob: 0.5
eval_batch_size: 16
