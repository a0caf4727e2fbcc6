"""Pre-training and LoRA fine-tuning of SmolVLM-architecture policies (Algorithm 1 steps 5-6)."""
