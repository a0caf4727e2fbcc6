"""Run llama.cpp's own ``convert_hf_to_gguf.py`` (argv after the vendor folder), one change.

The converter names a BPE tokenizer's pre-tokenizer by hashing how it splits a probe text and
refuses unknown hashes. The project's tiny tokenizer is byte-level BPE with GPT-2's split
regex, which llama.cpp calls ``gpt-2``; it is not in the converter's list. This wrapper
answers ``gpt-2`` for exactly that case (the tokenizer.json says so) and logs it; every other
tokenizer (the real SmolVLM maps to ``smollm``) goes through the converter unchanged.

Usage: ``python -m litevla.edge.convert VENDOR_DIR MODEL_DIR --outfile ... [--mmproj]``, with
VENDOR_DIR from ``litevla.edge.export.llama_cpp_source``: a folder that does not carry the
pinned sdist hash it was extracted from is refused before any of its code is imported.
"""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path

GPT2_BYTE_LEVEL = {"type": "ByteLevel", "add_prefix_space": False, "use_regex": True}


def is_gpt2_byte_level(model_dir: Path) -> bool:
    """Whether the folder's tokenizer pre-tokenizes exactly like GPT-2 (byte level + regex)."""
    tokenizer = json.loads((model_dir / "tokenizer.json").read_text())
    pre = tokenizer.get("pre_tokenizer") or {}
    return all(pre.get(key) == value for key, value in GPT2_BYTE_LEVEL.items())


def main() -> None:
    from litevla.edge.export import SDIST_SHA256, VERIFIED_FILE

    vendor = Path(sys.argv[1])
    marker = vendor / VERIFIED_FILE
    if not marker.is_file() or marker.read_text().strip() not in SDIST_SHA256.values():
        raise SystemExit(
            f"{vendor} lacks {VERIFIED_FILE} with a pinned sdist hash; let "
            "litevla.edge.export.llama_cpp_source() fetch and check the converter"
        )
    sys.path[:0] = [str(vendor), str(vendor / "gguf-py")]
    from conversion import base

    converter_choice = base.TextModel.get_vocab_base_pre

    def get_vocab_base_pre(self: base.TextModel, tokenizer: object) -> str:
        try:
            return converter_choice(self, tokenizer)
        except NotImplementedError:
            if not is_gpt2_byte_level(Path(self.dir_model)):
                raise
            logging.warning("LiteVLA: byte-level BPE with GPT-2's regex -> pre-tokenizer gpt-2")
            return "gpt-2"

    base.TextModel.get_vocab_base_pre = get_vocab_base_pre
    import convert_hf_to_gguf

    sys.argv = [str(vendor / "convert_hf_to_gguf.py"), *sys.argv[2:]]
    convert_hf_to_gguf.main()


if __name__ == "__main__":
    main()
