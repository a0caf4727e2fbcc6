"""SmolVLM (Idefics3) backbones: loading, the offline tiny base, the prompt, torch inference."""
