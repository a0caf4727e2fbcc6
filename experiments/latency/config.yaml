# Moving while reasoning: closed loop in held-out simulated arenas, each answer arriving
# `latency_s` sim seconds after its frame while the physics runs on (litevla eval sim).
first_seed: 2000          # held-out arenas (the default dataset is recorded in arenas 0-79)
episodes: 20
confirm_first_seeds: [3000, 4000]  # the claim's best policy again, in arenas not chosen on
latencies_s: [0, 0.1, 0.25, 0.5, 1, 2, 2.5, 5, 11]  # 11 s: the paper's Pi 4
executions: [stop_and_wait, replace_on_arrival, latency_aware]
# One tiny policy per label setting (PrepareConfig fields; `recoveries` per DAgger round and
# `rounds`): the default recipe, the plan recipe up to each of its rounds (litevla.recipe), and
# others on the default arenas with their own labels. plan_actions > 1 answers a plan: the
# operator's next runs within the horizon, one action each.
policies:
  - {chunk_horizon_s: 0.5}
  - {chunk_horizon_s: 1.0}
  - {chunk_horizon_s: 3.0, plan_actions: 2}    # a plan that outlasts two 1 s queries
  - {chunk_horizon_s: 3.0, plan_actions: 2, recoveries: 150}  # and the operator's recoveries
  - {chunk_horizon_s: 3.0, plan_actions: 2, recoveries: 150, rounds: 2}  # from the last's states
  # the same data, its last fine-tuning with another seed (train_seed, 0 unless given)
  - {chunk_horizon_s: 3.0, plan_actions: 2, recoveries: 150, rounds: 2, train_seed: 1}
# Measured before and left out of this run (README.md): 2 s chunks (like 1 s ones, but less
# accurate), two actions within 1.5 s and 1 s chunks labelled 1 s after the frame
# (lookahead_s: 1.0), both below one action per answer; two actions within 2.5 s and four
# within 3.0 s, which collided already at 0 s on the former base.
eval:                     # EvalConfig fields shared by every cell
  time_limit_s: 60.0
