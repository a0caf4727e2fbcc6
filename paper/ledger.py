"""Build ``paper/CLAIMS.md`` from ``claims.yaml`` and the results of real runs.

Each claim names a measurement (``source:key``); the functions below read it from the run that
produced it (Table 1's ``results.json``, the committed data card, the training defaults), so no
measured value is typed by hand. A claim whose run is missing says so instead of guessing.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import yaml

from experiments.latency import run as latency_run
from experiments.pi4_estimate import run as pi4_run
from experiments.table1 import real_weights as table1_real_weights
from experiments.table1 import run as table1_run

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
TABLE1_RESULTS = ROOT / table1_run.RESULTS
TABLE1_REAL_RESULTS = ROOT / table1_real_weights.RESULTS
DATA_CARD = ROOT / "data_cards/sim_default.json"
PAPER_TRAIN_CONFIG = ROOT / "configs/train/smolvlm_256m_paper.yaml"
PI4_RESULTS = ROOT / pi4_run.RESULTS
LATENCY_RESULTS = ROOT / latency_run.RESULTS
Measured = tuple[str, str, str]
"""(measured value, verdict, hardware or source)."""


def _table1_results() -> dict[str, Any] | None:
    return json.loads(TABLE1_RESULTS.read_text()) if TABLE1_RESULTS.exists() else None


def _hardware(results: dict[str, Any]) -> str:
    env, meta = results["environment"], results["latency"]["meta"]
    builds = [f"torch {meta['torch_kernels']}"] if meta.get("torch_kernels") else []
    if meta.get("openvino_kernels"):
        builds.append(meta["openvino_kernels"])
    if meta.get("llama_cpp_kernels"):
        builds.append(f"llama.cpp kernels: {meta['llama_cpp_kernels']}")
    build = f" ({'; '.join(builds)})" if builds else ""
    return f"{env['cpu']}, {meta['threads']} threads, {env['date']}{build}"


def table1(key: str) -> Measured:
    results = _table1_results()
    if results is None:
        return "not run", "not run yet", "`make reproduce-table1`"
    rows = table1_run.by_backend(results, "latency")
    if key == "under_1gb":
        peaks = {b: rows[b]["peak_rss_mb"] for b in ("gguf", "bnb-hybrid", "torch") if b in rows}
        text = ", ".join(f"{b} {mb:.0f} MB" for b, mb in peaks.items())
        verdict = "reproduced (gguf only)" if peaks.get("gguf", 1e9) < 1024 else "not reproduced"
        return f"peak RSS {text}", verdict, _hardware(results)
    if key == "same_architecture":
        seconds = rows["torch"]["median_s"]
        text = (
            f"one architecture, one measurement: {seconds:.2f} s here (random weights); the "
            "paper's 1080 s / 11 s = 98x cannot both hold for the same network"
        )
        return text, "inconsistent in the paper", _hardware(results)
    expected = yaml.safe_load((ROOT / "experiments/table1/expected.yaml").read_text())
    claims = {
        c: v
        for c, v in zip(expected["claims"], table1_run.verdicts(results, expected), strict=True)
    }
    _, _, measured, verdict = claims[key]
    if key in REAL_WEIGHT_KEYS:
        real, real_verdict = real_weights(key, expected["claims"][key])
        measured = f"tiny policy: {measured}; real SmolLM2 weights: {real}"
        verdict = f"{verdict} (tiny policy); {real_verdict} (real SmolLM2 weights)"
    return measured, verdict, _hardware(results)


REAL_WEIGHT_KEYS = ("nf4_unstable", "hybrid_memory_saving")


def real_weights(key: str, claim: dict[str, Any]) -> tuple[str, str]:
    """Table 1's figure for ``key`` on SmolVLM-256M with the released SmolLM2 (real_weights.py)."""
    if not TABLE1_REAL_RESULTS.exists():
        return "not run (`python -m experiments.table1.real_weights`)", "not run yet"
    results = json.loads(TABLE1_REAL_RESULTS.read_text())
    rows = {row["backend"]: row for row in results["rows"]}
    if key == "hybrid_memory_saving":
        saving, full = (1 - rows[b]["size_ratio"] for b in ("bnb-hybrid", "bnb-nf4"))
        holds = abs(saving - claim["expected"]) <= claim["tolerance"]
        return f"hybrid {saving:.0%} (full NF4 {full:.0%})", _verdict(holds)
    pairs = [("bnb-hybrid", "bnb-nf4"), ("gguf-q4_0-hybrid", "gguf-q4_0-full")]
    text = "; ".join(
        f"{h} {rows[h]['agreement']:.1%} / {f} {rows[f]['agreement']:.1%} next-token agreement, "
        f"perplexity {rows[h]['perplexity']:.2f} / {rows[f]['perplexity']:.2f} "
        f"(fp32 {rows['torch']['perplexity']:.2f})"
        for h, f in pairs
    )
    gaps = [rows[h]["agreement"] - rows[f]["agreement"] for h, f in pairs]
    if results.get("policy"):
        actions = {row["backend"]: row for row in results["policy"]["rows"]}
        text += "; the SmolLM2 policy's actions: " + ", ".join(
            f"{h} {actions[h]['agreement']:.1%} / {f} {actions[f]['agreement']:.1%}"
            for h, f in pairs
        )
        gaps += [actions[h]["agreement"] - actions[f]["agreement"] for h, f in pairs]
    return text, _verdict(max(gaps) >= claim["min_gap"])


def data_card(key: str) -> Measured:
    card = json.loads(DATA_CARD.read_text())
    classes = ", ".join(f"{name} {count}" for name, count in card["per_class"].items())
    text = f"simulated default: {card['samples']} pairs ({classes})"
    return (
        text,
        "not testable here (the TurtleBot dataset is not public)",
        "data_cards/sim_default.json",
    )


def config(key: str) -> Measured:
    from litevla.config import load_config
    from litevla.data.prepare import PrepareConfig
    from litevla.model.build import SIGLIP_MEAN, SIGLIP_STD
    from litevla.training.config import TrainConfig

    train, prepare = TrainConfig(), PrepareConfig()
    paper = load_config(TrainConfig(), PAPER_TRAIN_CONFIG)
    if key == "split":
        holds = abs(prepare.val_fraction - 0.15) < 1e-9
        return f"val_fraction {prepare.val_fraction} (by episode)", _verdict(holds), "PrepareConfig"
    if key == "lora":
        lora = paper.lora
        text = (
            f"r={lora.r}, alpha={lora.alpha}, dropout={lora.dropout}, "
            f"{'/'.join(lora.target_modules)}, {paper.optim.epochs:g} epochs (the tiny default "
            f"trains {train.optim.epochs:g} epochs with the same adapters and "
            f"vision_tower={train.lora.vision_tower})"
        )
        targets = ("q_proj", "k_proj", "v_proj", "o_proj", "gate_proj")
        adapters = (lora.r, lora.alpha, lora.dropout, lora.target_modules, lora.vision_tower)
        holds = adapters == (8, 8, 0.1, targets, "lora") and paper.optim.epochs == 2.0
        holds = holds and replace(train.lora, vision_tower="lora") == lora
        return text, _verdict(holds), PAPER_TRAIN_CONFIG.relative_to(ROOT).as_posix()
    size = prepare.image_size
    text = f"{size[0]}x{size[1]}, mean {SIGLIP_MEAN}, std {SIGLIP_STD}, hflip p={train.hflip_prob}"
    return text, _verdict(tuple(size) == (224, 224) and train.hflip_prob > 0), "PrepareConfig"


def pi4_estimate(key: str) -> Measured:
    if not PI4_RESULTS.exists():
        return "not run", "not run yet", "`python -m experiments.pi4_estimate.run`"
    rows = {row["backend"]: row for row in json.loads(PI4_RESULTS.read_text())["rows"]}
    text = (
        f"ESTIMATE {rows[key]['estimate_s']:.1f} s per query from measured FLOPs and bytes and "
        "assumed Pi 4 rates (`experiments/pi4_estimate/RESULTS.md`)"
    )
    return text, "not testable here (no Raspberry Pi 4)", "experiments/pi4_estimate/config.yaml"


def latency(key: str) -> Measured:
    """The default policy's figures; the verdict of the policy that supports the claim best
    (``claim_policy``), named, with the checks it missed, in the sweep's arenas, in the
    other arenas it was driven in again and fine-tuned again with other seeds."""
    if not LATENCY_RESULTS.exists():
        return "not run", "not run yet", "`python -m experiments.latency.run`"
    results = json.loads(LATENCY_RESULTS.read_text())

    default = latency_run.default_policy_name()
    default_execution = results["environment"]["default_execution"]
    default_cells = latency_run._cells(results, default, default_execution)
    text = "default policy: " + ", ".join(
        f"{cell['latency_s']:g} s: {cell['success_rate']:.0%} success"
        + ("" if (time_s := cell["mean_time_to_target_s"]) is None else f" in {time_s:.1f} s")
        for cell in sorted(default_cells, key=lambda cell: cell["latency_s"])
    )
    best, execution, missed = latency_run.claim_policy(results)
    checked = f"{latency_run.CHECKED_LATENCY_S:g}-{latency_run.SLOW_LATENCY_S:g} s"
    slowest = max(latency_run._cells(results, best, execution), key=lambda c: c["latency_s"])
    verdict = (
        (
            f"not reproduced at {checked} (missed: {'; '.join(missed)})"
            if missed
            else f"reproduced at {checked}"
        )
        + "; "
        + _verdict(slowest["success_rate"] >= 0.8)
        + f" at {slowest['latency_s']:g} s ({slowest['success_rate']:.0%} success"
        + ("" if (time_s := slowest["mean_time_to_target_s"]) is None else f" in {time_s:.1f} s")
        + ")"
    )
    elsewhere = [
        (f"arenas {other['arenas']}", latency_run.missed_checks(other, best, execution))
        for other in results.get("confirmations", [])
    ]
    elsewhere += [
        (
            f"fine-tuned again with seed {results['policies'][again]['labels']['train_seed']}",
            latency_run.missed_checks(results, again, execution),
        )
        for again in latency_run.retrainings(results, best)
    ]
    for where, missed_there in elsewhere:
        verdict += f"; {where}: " + (
            f"missed {'; '.join(missed_there)}" if missed_there else "every check held"
        )
    labels = latency_run.describe(results["policies"][best]["labels"])
    env = results["environment"]
    origin = f"simulated, arenas {env['arenas']}; verdict from {labels}, `{execution}`"
    return text, verdict, origin


def _verdict(holds: bool) -> str:
    return "reproduced" if holds else "not reproduced"


SOURCES: dict[str, Callable[[str], Measured]] = {
    "table1": table1,
    "data_card": data_card,
    "config": config,
    "pi4_estimate": pi4_estimate,
    "latency": latency,
}


def build(out: Path = HERE / "CLAIMS.md") -> Path:
    claims = yaml.safe_load((HERE / "claims.yaml").read_text())
    lines = [
        "# Claims ledger",
        "",
        "Generated by `make reproduce` (`python -m paper.ledger`) from `claims.yaml` and the runs; "
        "do not edit. Verdicts: reproduced, not reproduced, not testable here, not run yet, "
        "inconsistent in the paper.",
        "",
        "| id | claim | where | expected | measured here | verdict | hardware / source |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for claim in claims:
        source, key = claim["measure"].split(":")
        measured, verdict, origin = SOURCES[source](key)
        lines.append(
            f"| {claim['id']} | {claim['claim']} | {claim['where']} | {claim['expected']} | "
            f"{measured} | {verdict} | {origin} |"
        )
    out.write_text("\n".join(lines) + "\n")
    return out


if __name__ == "__main__":
    print(f"wrote {build()}")
