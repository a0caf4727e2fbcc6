# Instruction following: the target is any of the four colours and the instruction names it.
# The recipes (litevla.recipe), each built unless current: SmolLM2-135M-Instruct (the paper's
# language model) and the tiny default beside it, on the same benchmark-family dataset.
recipes: [instruction-smollm2, instruction]
first_seed: 3000          # held-out arenas; every colour is the target in the same 20 arenas
episodes: 20
colours: [red, green, blue, yellow]
eval:                     # EvalConfig fields: one query per chunk, answers at once
  time_limit_s: 30.0      # nine times the operator's time to target
  stall_s: 2.0            # stopped short of the target for 2 s: a failure, ended early
  executor: {execution: stop_and_wait}
