"""Which part's precision costs the GGUF export its agreement with torch fp32.

The GGUF exports drive worse than the checkpoints they came from, and they disagree with fp32
on one closed-loop frame in six to eight (``closed_loop.json``). Its parts differ from fp32
in three ways at once: the decoder's weights at Q4_0 (and llama.cpp's 8-bit activations in
their dot products), the vision tower at f16, and llama.cpp's own arithmetic and image
preprocessing. ``python -m experiments.table1.gguf_parts`` drives a policy on the first
episodes of each family of the benchmark's ``dev`` split (design, never reporting, so an
export chosen from this is not chosen on ``test``), keeps the frames it queried, and scores
exports that each change one part (:data:`VARIANTS`) on the same frames with ``litevla bench
latency``'s agreement pass. An export with every part at F32 isolates llama.cpp from the
precision. Writes ``results/gguf_parts.json`` (committed) and renders ``RESULTS.md`` again.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, replace
from typing import Any, Literal

from experiments.table1.closed_loop import drive_and_keep
from experiments.table1.run import PACKAGES, RESULTS, render
from litevla.hardware import environment, git_revision

GGUF_PARTS = RESULTS.with_name("gguf_parts.json")


@dataclass(frozen=True)
class Variant:
    """One GGUF export: its decoder's and its tower's precision."""

    quant: Literal["Q4_0", "Q8_0", "F16", "F32"]
    """The decoder layers' and word embeddings' type; the output tensor stays F32 (hybrid)."""
    mmproj_type: Literal["f16", "bf16", "f32"]
    """The vision tower and connector."""
    what: str


VARIANTS = (
    Variant("Q4_0", "f16", "the export's defaults"),
    Variant("Q4_0", "bf16", "tower at bf16 (this CPU's choice)"),
    Variant("Q4_0", "f32", "tower at F32"),
    Variant("Q8_0", "f16", "decoder at Q8_0"),
    Variant("F32", "f16", "decoder at F32"),
    Variant("F32", "f32", "every part at F32: llama.cpp itself"),
)


@dataclass(frozen=True)
class Drive:
    """The policy whose closed-loop frames are scored."""

    checkpoint: str
    """A shipped merged checkpoint's short name (:mod:`litevla.shipped`)."""
    episodes_per_family: int
    frames: int
    """Frames scored, spread evenly over those the policy queried."""


DRIVES = {
    "default": Drive("default", 10, 400),
    "smollm2": Drive("smollm2", 2, 100),
}
"""The SmolLM2 policy on fewer episodes and frames: each of its torch queries costs about a
second, and each variant is a fresh export of SmolVLM-256M."""


def run(name: str, spec: Drive) -> dict[str, Any]:
    """Drive ``spec``'s policy on ``dev`` under torch fp32 and score every variant."""
    from litevla.runtime.bench import measure

    commit, started = git_revision(), time.perf_counter()
    scoring, driven = drive_and_keep(
        f"gguf_parts_frames_{name}", spec.checkpoint, spec.episodes_per_family, spec.frames, "dev"
    )
    config = replace(scoring, backends=("torch", "gguf"), gguf_hybrid=True)
    rows = []
    for variant in VARIANTS:
        scored = measure(replace(config, gguf_quant=variant.quant, mmproj_type=variant.mmproj_type))
        gguf = next(row for row in scored["rows"] if row["backend"] == "gguf")
        rows.append(
            {
                "quant": variant.quant,
                "mmproj_type": variant.mmproj_type,
                "what": variant.what,
                "agreement": gguf["agreement"],
                "raw_parse_failures": gguf["raw_parse_failures"],
                "weight_mb": gguf["weight_mb"],
            }
        )
        print(f"{variant.what}: agreement {gguf['agreement']:.1%}", flush=True)
    return {
        **driven,
        "rows": rows,
        "commit": commit,
        "minutes": round((time.perf_counter() - started) / 60, 1),
        "environment": environment(PACKAGES),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policies", nargs="+", choices=list(DRIVES), default=list(DRIVES))
    args = parser.parse_args()
    committed = json.loads(GGUF_PARTS.read_text()) if GGUF_PARTS.exists() else {}
    policies = dict(committed.get("policies", {}))
    for name in args.policies:
        policies[name] = run(name, DRIVES[name])
    GGUF_PARTS.write_text(json.dumps({"policies": policies}, indent=2) + "\n")
    print(f"wrote {GGUF_PARTS} and {render(json.loads(RESULTS.read_text()))}")


if __name__ == "__main__":
    main()
