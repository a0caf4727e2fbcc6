"""Where the default runs live: every default folder under ``runs/``, named once.

Paths are relative to the working directory, the checkout where ``make`` and ``litevla`` run.
Configs and command-line options take any other folder.
"""

from __future__ import annotations

from pathlib import Path

RUNS = Path("runs")
DEFAULT_DATASET = RUNS / "data" / "sim_default"
"""The default simulated teleop dataset, recorded when missing (:mod:`litevla.recipe`)."""
ROBOT_DATASET = RUNS / "data" / "robot"
"""Where ``litevla-capture`` records teleop episodes on a robot."""
TINY_BASE_DIR = RUNS / "models" / "tiny-sim-pretrained"
"""The pre-trained tiny base (:mod:`litevla.training.tiny_base`), reused once built."""
SMOLLM2_SIM_BASE_DIR = RUNS / "models" / "smollm2-sim"
"""SmolLM2-135M-Instruct behind the tiny base's tower (:mod:`litevla.model.smolvlm`)."""
SMOLVLM_SMOLLM2_DIR = RUNS / "models" / "smolvlm-256m-smollm2"
"""SmolVLM-256M with SmolLM2-135M-Instruct's released weights and a random vision tower: the
one model every row of Table 1 is measured on (:mod:`experiments.table1`)."""
DEFAULT_RUN = RUNS / "train" / "tiny_sim"
"""The default policy's training run (``make train``): adapter, ``merged/``, model card."""
DEFAULT_CHECKPOINT = DEFAULT_RUN / "merged"
"""The default policy's merged FP32 checkpoint, the default of every torch backend."""
EDGE_EXPORT = RUNS / "edge" / "tiny_sim"
"""The default policy's GGUF export: ``make demo`` writes it, ``litevla-infer`` loads it."""
EVAL_OUT = RUNS / "eval"
"""``litevla eval sim`` results for a checkpoint outside a training run."""
DEMO_OUT = RUNS / "demo"
"""``make demo``'s report and figures."""
LATENCY_WORK = RUNS / "bench" / "latency"
"""What ``litevla bench latency`` prepares once: NF4 folders, GGUF exports, random weights."""
EXPERIMENTS = RUNS / "experiments"
"""Each experiment's saved measurements, ``<name>/results.json``."""
