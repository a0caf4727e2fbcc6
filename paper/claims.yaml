# The paper's claims, each with where it is made and the expected value, written by hand.
# `python -m paper.ledger` joins each by id with the row an experiment's claims() computes
# from its committed results, and writes CLAIMS.md.
- id: hybrid-speedup
  claim: NF4 backbone with an FP32 projection head runs about 9x faster than FP32 LiteVLA
  where: Abstract, Sec. I contributions, Sec. IV, Table I
  expected: 9x
- id: nf4-fastest
  claim: Full NF4 is the fastest variant of Table I
  where: Table I, Sec. IV
  expected: bnb-nf4 fastest
- id: memory-saving
  claim: The hybrid NF4 design uses about 75% less memory than FP32
  where: Sec. I contributions, Figure 2 (experiments/figure2)
  expected: 75% less weight memory (SmolVLM-256M with SmolLM2's released weights, Table 1's model)
- id: nf4-unstable
  claim: Quantizing the projection head too makes outputs unstable; the hybrid stays stable
  where: Table I, Sec. IV
  expected: full NF4 less stable than hybrid (tiny policy's actions; real SmolLM2 weights' next tokens)
- id: smolvlm-under-1gb
  claim: SmolVLM-256M runs inference in under 1 GB of memory
  where: Sec. III (SmolVLM)
  expected: peak RSS < 1024 MB
- id: baseline-rate
  claim: The baseline answers a query in about 11 s on a Raspberry Pi 4 CPU, i.e. 0.09 Hz
  where: Sec. III, Table I
  expected: 11 s per query on a Raspberry Pi 4
- id: moving-while-reasoning
  claim: Action chunking keeps the robot moving and reaching its goal while the model reasons at 0.09 Hz (about 11 s per query)
  where: Sec. I contributions, Sec. III (ROS 2 integration), Sec. VI
  expected: the task done, the robot moving, at ~11 s per query
- id: fp32-vs-baseline
  claim: FP32 LiteVLA (LoRA merged) takes about 18 min per forward pass where the FP32 baseline takes 11 s
  where: Table I, Sec. IV
  expected: 1080 s vs 11 s for one architecture
- id: dataset-size
  claim: 15 083 teleoperated image-action pairs; about 13 000 used, 1 152 backward and about 2 990 per other class
  where: Sec. III (dataset; experiments/dataset)
  expected: 15 083 pairs / ~13 000 used
- id: split
  claim: Training and validation are split 85:15
  where: Sec. III (training)
  expected: 0.15 validation
- id: lora
  claim: LoRA rank 8, alpha 8, dropout 0.1 on the q, k, v, o and gate projections, about two epochs
  where: Sec. III (training)
  expected: r=8, alpha=8, dropout=0.1, q/k/v/o/gate, 2 epochs
- id: preprocess
  claim: Frames are resized to 224 x 224, normalised and randomly flipped
  where: Sec. III (training)
  expected: 224 px, normalised, horizontal flip
