# Instruction following: the target is any of the four colours and the instruction names it.
# The dataset is recorded when missing: the default recipe's 80 arenas, targets of all colours.
dataset:
  out: runs/data/sim_colours
  episodes: 80
  seed: 0
  record: {sim: {target_colours: [red, green, blue, yellow]}, show_progress: false}
# Training configs, each trained when runs/ lacks it: SmolLM2-135M-Instruct (the paper's
# language model) and the tiny default beside it on the same data.
policies: [configs/train/smollm2_sim.yaml, configs/train/tiny_sim_colours.yaml]
first_seed: 3000          # held-out arenas; every colour is the target in the same 20 arenas
episodes: 20
colours: [red, green, blue, yellow]
eval:                     # EvalConfig fields: one query per chunk, answers at once
  time_limit_s: 30.0      # nine times the operator's time to target
  stall_s: 2.0            # stopped short of the target for 2 s: a failure, ended early
  executor: {execution: stop_and_wait}
