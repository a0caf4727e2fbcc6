"""Edge export: a merged checkpoint to GGUF for llama-cpp-python (run where torch is).

``export`` writes the text model, the mmproj and ``export.json``; ``convert`` runs llama.cpp's
converter in its own process. The runtime that loads the export is
:mod:`litevla.runtime.gguf_backend`, beside the torch backends; it reads the file names defined
in ``export`` and imports nothing else from here.
"""
