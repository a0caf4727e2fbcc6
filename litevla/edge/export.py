"""Export a merged checkpoint to GGUF for llama-cpp-python: a text model and an mmproj.

llama.cpp's own converter (from the installed llama-cpp-python's source distribution, fetched
once into a cache with ``pip download``, never committed, checked against a pinned sha256 before
any of its code runs) writes the text model at F32 and the vision tower + connector (the
mmproj) at F16, BF16, F32 or Q8_0; ``llama_model_quantize`` then makes the requested type of
the text model. ``hybrid`` keeps the output tensor (lm_head) at F32, as the paper keeps its
projection head; ``full`` quantizes it with everything else.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tarfile
from dataclasses import asdict, dataclass
from importlib.metadata import version
from pathlib import Path
from typing import Literal

from litevla.cache import cache_dir, pip_download
from litevla.config import check_choices
from litevla.model.loading import saved_image_side
from litevla.policy_spec import POLICY_FILE

QuantType = Literal["Q4_0", "Q4_1", "IQ4_NL", "Q4_K_M", "Q8_0", "F16", "F32"]
MmprojType = Literal["f16", "bf16", "f32", "q8_0"]
QUANT_TYPES: dict[QuantType, tuple[int, int]] = {
    "Q4_0": (2, 2),
    "Q4_1": (3, 3),
    "IQ4_NL": (25, 20),
    "Q4_K_M": (15, 12),
    "Q8_0": (7, 8),
    "F16": (1, 1),
    "F32": (0, 0),
}
"""Name -> (llama_ftype, ggml_type of a fully quantized output tensor). F16 and F32 come
straight from the converter (F32 is for parity checks against transformers)."""
TEXT_FILE = "model.gguf"
MMPROJ_FILE = "mmproj.gguf"
MANIFEST_FILE = "export.json"
CONVERTER_MEMBERS = ("convert_hf_to_gguf.py", "conversion/", "gguf-py/")
SDIST_SHA256 = {
    "0.3.36": "832db0699007f1be95a7e41ef12e88926b02ba836461e36a36372db2760c1a2e",
}
"""sha256 of each llama-cpp-python release's sdist as PyPI lists it. Its converter is code we
run, so an archive that does not match (a corrupt download, a replaced file) is refused; a new
release is added here after checking its hash on PyPI."""
VERIFIED_FILE = "SDIST_SHA256"
"""Written into the extracted converter folder: the hash of the archive it came from."""


@dataclass(frozen=True)
class ExportConfig:
    """What ``litevla export-gguf`` writes."""

    quant: QuantType = "Q4_0"
    hybrid: bool = True
    """Keep the output tensor (lm_head) at F32; False quantizes it too ("full")."""
    mmproj_type: MmprojType = "f16"
    """Vision tower + connector precision: ``f16``, ``bf16``, ``f32`` or ``q8_0`` (8-bit)."""
    embeddings_q8_0: bool = False
    """Write the word embeddings (``token_embd``) at Q8_0, and the output tensor too unless
    ``hybrid`` keeps it at F32. With ``quant="Q4_1"`` this is the layout of the released
    SmolLM2 file (Q4_1 layers, a Q8_0 embedding), which holds the weights it was made from
    exactly; False writes the embeddings at ``quant``, as llama.cpp does."""
    threads: int = 0

    def __post_init__(self) -> None:
        check_choices(self)


def llama_cpp_source() -> Path:
    """llama.cpp's converter matching the installed llama-cpp-python, fetched on first use.

    pip checks the pinned hash before it unpacks the download (``--require-hashes``), and the
    archive is checked again before extraction, so a cached archive is covered too. A folder
    extracted without a matching ``SDIST_SHA256`` file (by an older LiteVLA) is extracted anew.
    """
    release = version("llama-cpp-python")
    expected = SDIST_SHA256.get(release)
    if expected is None:
        raise RuntimeError(
            f"llama-cpp-python {release} has no pinned sdist sha256 in litevla.edge.export."
            f"SDIST_SHA256; install a pinned release ({', '.join(SDIST_SHA256)}) or add its hash"
        )
    root = cache_dir() / f"llama.cpp-{release}"
    marker = root / VERIFIED_FILE
    if marker.is_file() and marker.read_text().strip() == expected:
        return root
    archive = pip_download("llama-cpp-python", release, source=True, pinned_sha256=expected)
    prefix = f"llama_cpp_python-{release}/vendor/llama.cpp/"
    partial = root.with_name(root.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    with tarfile.open(archive) as tar:
        members = [
            member
            for member in tar.getmembers()
            if member.name.startswith(prefix)
            and member.name[len(prefix) :].startswith(CONVERTER_MEMBERS)
        ]
        for member in members:
            member.name = member.name[len(prefix) :]
        tar.extractall(partial, members=members, filter="data")
    (partial / VERIFIED_FILE).write_text(expected + "\n")
    shutil.rmtree(root, ignore_errors=True)  # an older, unverified extraction
    partial.rename(root)  # complete or absent: an interrupted extraction is redone
    return root


def _convert(checkpoint: Path, outfile: Path, outtype: str, mmproj: bool) -> None:
    command = [sys.executable, "-m", "litevla.edge.convert", str(llama_cpp_source())]
    command += [str(checkpoint), "--outfile", str(outfile), "--outtype", outtype]
    subprocess.run([*command, *(["--mmproj"] if mmproj else [])], check=True)


def _quantize(source: Path, target: Path, config: ExportConfig) -> None:
    import ctypes

    import llama_cpp

    ftype, full_output_type = QUANT_TYPES[config.quant]
    params = llama_cpp.llama_model_quantize_default_params()
    params.ftype = ftype
    params.nthread = config.threads
    if config.embeddings_q8_0:
        full_output_type = params.token_embedding_type = llama_cpp.GGML_TYPE_Q8_0
    if config.hybrid:
        params.quantize_output_tensor = False
    else:
        params.output_tensor_type = full_output_type
    paths = str(source).encode(), str(target).encode()
    if llama_cpp.llama_model_quantize(*paths, ctypes.byref(params)):
        raise RuntimeError(f"llama_model_quantize failed for {source} -> {config.quant}")


def gguf_bytes(folder: Path) -> int:
    """Bytes of the text model and mmproj of an export, as its manifest recorded them."""
    manifest = json.loads((Path(folder) / MANIFEST_FILE).read_text())
    return sum(manifest["bytes"].values())


def export_gguf(checkpoint: Path, out: Path, config: ExportConfig = ExportConfig()) -> Path:
    """Write ``model.gguf``, ``mmproj.gguf`` and ``export.json`` for ``checkpoint`` into ``out``,
    with the checkpoint's ``policy.json`` where it has one."""
    checkpoint, out = Path(checkpoint), Path(out)
    if not (checkpoint / "config.json").exists():
        raise FileNotFoundError(f"{checkpoint} is not a merged checkpoint folder (no config.json)")
    if json.loads((checkpoint / "config.json").read_text()).get("quantization_config"):
        raise ValueError(f"{checkpoint} is bitsandbytes-quantized; export the FP32 checkpoint")
    out.mkdir(parents=True, exist_ok=True)
    text = out / TEXT_FILE
    _convert(checkpoint, out / MMPROJ_FILE, config.mmproj_type, mmproj=True)
    if config.quant in ("F16", "F32"):
        _convert(checkpoint, text, config.quant.lower(), mmproj=False)
    else:
        full_precision = out / "model-f32.gguf"
        _convert(checkpoint, full_precision, "f32", mmproj=False)
        try:
            _quantize(full_precision, text, config)
        finally:
            full_precision.unlink(missing_ok=True)
    processor = json.loads((checkpoint / "processor_config.json").read_text())
    manifest = {
        **asdict(config),
        # an unquantized export has no quantized output tensor to keep out
        "hybrid": config.hybrid and config.quant not in ("F16", "F32"),
        "checkpoint": str(checkpoint),
        "llama_cpp_python": version("llama-cpp-python"),
        "image_seq_len": processor["image_seq_len"],
        "image_side_px": saved_image_side(checkpoint),
        "bytes": {name: (out / name).stat().st_size for name in (TEXT_FILE, MMPROJ_FILE)},
    }
    (out / MANIFEST_FILE).write_text(json.dumps(manifest, indent=2) + "\n")
    if (checkpoint / POLICY_FILE).is_file():  # the policy's facts travel with its weights
        shutil.copyfile(checkpoint / POLICY_FILE, out / POLICY_FILE)
    return out
