"""Edge deployment: GGUF export (run where torch is) and the llama-cpp-python runtime.

The runtime (:mod:`litevla.edge.gguf_policy`) needs only the ``edge`` extra: llama-cpp-python,
numpy and pillow. It never imports torch, so it installs on a Raspberry Pi.
"""
