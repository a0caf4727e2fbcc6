# Moving while reasoning: closed loop in held-out simulated arenas, each answer arriving
# `latency_s` sim seconds after its frame while the physics runs on (litevla eval sim).
first_seed: 2000          # held-out arenas (the default dataset is recorded in arenas 0-79)
episodes: 20
latencies_s: [0, 0.1, 0.25, 0.5, 1, 2, 2.5, 5, 11]  # 11 s: the paper's Pi 4
executions: [stop_and_wait, replace_on_arrival, latency_aware]
# One tiny policy per label setting (PrepareConfig fields, and `recoveries`: see `recovery`):
# the default recipe with its own labels, the others on the default dataset's episodes
# relabelled. plan_actions > 1 answers a plan: the operator's next runs within the horizon, one
# action each. lookahead_s labels each frame with the operator's command that much later: the
# answer of a policy that needs that long names what to do when it arrives.
policies:
  - {chunk_horizon_s: 0.5}
  - {chunk_horizon_s: 1.0}
  - {chunk_horizon_s: 2.0}
  - {chunk_horizon_s: 1.5, plan_actions: 2}
  - {chunk_horizon_s: 1.0, lookahead_s: 1.0}   # labelled for an answer 1 s after its frame
  - {chunk_horizon_s: 3.0, plan_actions: 2}    # a plan that outlasts two 1 s queries
  - {chunk_horizon_s: 3.0, plan_actions: 2, recoveries: 150}  # and the operator's recoveries
recovery:                 # a policy's `recoveries`: the operator's episodes from states the same
  arenas: [0, 80]         # labels' policy visited in the default dataset's arenas (both splits),
  execution: latency_aware  # each answer arriving after one of latencies_s (drawn per query);
  every_s: 1.0            # a state every second of its drives, `recoveries` of them at random,
  duration_s: 3.0         # the operator driving this long from each (one round of DAgger)
  seed: 0
# Tried and left out, since the tiny policy collided already at 0 s (README.md): two actions
# within 2.5 s, four within 3.0 s (on the former tiny base, as was two within 3.0 s).
eval:                     # EvalConfig fields shared by every cell
  time_limit_s: 60.0
