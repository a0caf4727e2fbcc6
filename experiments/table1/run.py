"""Table 1 re-measured: latency, memory and stability of every LiteVLA variant on this machine.

``python -m experiments.table1.run`` (``make reproduce-table1``) runs the latency benchmark on
SmolVLM-256M holding SmolLM2-135M-Instruct's released weights (the tower random), the model
:mod:`experiments.table1.real_weights` scores, at its own 512 px and at the small image size of
the project's bar, and the stability pass on the shipped tiny policy, saves
``results/results.json`` here (committed) and writes ``RESULTS.md`` and ``table1.png`` here.
``--render-only`` rewrites those two from the saved results.

The backend recommended for deployment is chosen from the CPU's flags, so its bars hold or fail
per kind of CPU. ``--other-cpu`` saves the same run under ``results/other_cpus/`` instead, one
file per host id, and ``RESULTS.md`` gives each such host's rows and bars after the reference
run's; the paper's claims are read from the reference run alone.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path
from typing import Any

import yaml

from experiments.claims import Claim, committed_results, not_run, results_dir
from litevla.figures import saved_figure
from litevla.hardware import environment, host_id

HERE = Path(__file__).resolve().parent
RESULTS = results_dir("table1") / "results.json"
"""The committed results, beside ``real_weights.json`` (:mod:`experiments.table1.real_weights`)."""
OTHER_CPUS = RESULTS.parent / "other_cpus"
"""The same run on other kinds of CPU, one ``<host id>.json`` each (:func:`other_cpu_path`)."""
EXPECTED = HERE / "expected.yaml"
PACKAGES = ("torch", "transformers", "bitsandbytes", "llama-cpp-python", "openvino")


SECTIONS = ("latency", "stability", "small_image")
"""The ``config.yaml`` sections, each one ``litevla bench latency`` run."""


def by_backend(results: dict[str, Any], section: str) -> dict[str, dict[str, Any]]:
    """One section's rows, keyed by backend."""
    return {row["backend"]: row for row in results[section]["rows"]}


CLAIM_IDS = (
    "hybrid-speedup",
    "nf4-fastest",
    "memory-saving",
    "nf4-unstable",
    "smolvlm-under-1gb",
    "fp32-vs-baseline",
)


def with_real_weights(results: dict[str, Any]) -> dict[str, Any]:
    """``results`` as :func:`claims` takes them, beside the committed real-weight rows if any."""
    return committed_results("table1") | {"results": results}


def hardware(results: dict[str, Any]) -> str:
    """The machine, threads and kernels of a latency run, for a ledger row's evidence."""
    env, meta = results["environment"], results["latency"]["meta"]
    builds = [f"torch {meta['torch_kernels']}"] if meta.get("torch_kernels") else []
    if meta.get("openvino_kernels"):
        builds.append(meta["openvino_kernels"])
    if meta.get("llama_cpp_kernels"):
        builds.append(f"llama.cpp kernels: {meta['llama_cpp_kernels']}")
    build = f" ({'; '.join(builds)})" if builds else ""
    return f"{env['host']}, {meta['threads']} threads, {env['date']}{build}"


def claims(results: dict[str, Any]) -> list[Claim]:
    """The claims Table 1 bears on, from ``results/results.json`` and, where committed,
    ``results/real_weights.json`` (the released SmolLM2 weights inside SmolVLM-256M)."""
    if "results" not in results:
        return not_run(CLAIM_IDS, "make reproduce-table1")
    measured, real = results["results"], results.get("real_weights")
    actions = smollm2_actions(results.get("closed_loop"))
    expected = yaml.safe_load(EXPECTED.read_text())["claims"]
    evidence = hardware(measured)
    latency, stability = by_backend(measured, "latency"), by_backend(measured, "stability")
    out = []
    claim = expected["hybrid_speedup"]
    speedup = latency["bnb-hybrid"]["speedup"]
    holds = speedup >= claim["expected"] / claim["tolerance_factor"]
    out.append(Claim("hybrid-speedup", f"{speedup:.2f}x", holds, evidence))
    fastest = min(("torch", "bnb-hybrid", "bnb-nf4"), key=lambda b: latency[b]["median_s"])
    text = f"{fastest} ({latency[fastest]['median_s']:.2f} s)"
    out.append(Claim("nf4-fastest", text, fastest == "bnb-nf4", evidence))
    claim = expected["hybrid_memory_saving"]
    out.append(_memory_saving(latency, measured["latency"]["meta"], claim, evidence))
    out.append(_nf4_unstable(stability, real, actions, expected["nf4_unstable"], evidence))
    peaks = {b: latency[b]["peak_rss_mb"] for b in ("gguf", "bnb-hybrid", "torch") if b in latency}
    text = "peak RSS " + ", ".join(f"{b} {mb:.0f} MB" for b, mb in peaks.items())
    under = [b for b, mb in peaks.items() if mb < 1024]
    qualifier = f"({', '.join(under)} only)" if under and len(under) < len(peaks) else ""
    out.append(Claim("smolvlm-under-1gb", text, bool(under), evidence, qualifier=qualifier))
    text = (
        f"one architecture, one measurement: {latency['torch']['median_s']:.2f} s here; the "
        "paper's 1080 s / 11 s = 98x cannot both hold for the same network"
    )
    out.append(Claim("fp32-vs-baseline", text, None, evidence, "inconsistent"))
    return out


def _memory_saving(
    latency: dict[str, Any], meta: dict[str, Any], claim: dict[str, Any], evidence: str
) -> Claim:
    """Weight memory saved by the hybrid on SmolVLM-256M; the text names the embeddings'
    share, since bitsandbytes keeps them at FP32 and the saving depends on it."""
    saving, full = (1 - latency[b]["size_ratio"] for b in ("bnb-hybrid", "bnb-nf4"))
    embeddings = meta.get("word_embeddings_fp32_mb")
    text = f"hybrid {saving:.0%} (full NF4 {full:.0%})"
    if embeddings:
        text += (
            f"; both keep the word embeddings at FP32 (bitsandbytes never quantizes them), "
            f"{embeddings:.0f} MB of the hybrid's {latency['bnb-hybrid']['weight_mb']:.0f} MB"
        )
    holds = abs(saving - claim["expected"]) <= claim["tolerance"]
    return Claim("memory-saving", text, holds, evidence)


def smollm2_actions(closed_loop: dict[str, Any] | None) -> dict[str, Any]:
    """The SmolLM2 policy's closed-loop rows by backend (``closed_loop.json``), empty where
    it was not driven."""
    entry = (closed_loop or {}).get("policies", {}).get("smollm2")
    return {row["backend"]: row for row in entry["rows"]} if entry else {}


def _nf4_unstable(
    stability: dict[str, Any],
    real: dict[str, Any] | None,
    actions: dict[str, Any],
    claim: dict[str, Any],
    evidence: str,
) -> Claim:
    """Full NF4 less stable than the hybrid: on the tiny policy's actions and, where run, on
    the real weights' next tokens and the SmolLM2 policy's actions on the frames it met in
    closed loop; every pair must show it."""
    hybrid, full = stability["bnb-hybrid"], stability["bnb-nf4"]
    failures = [hybrid.get("raw_parse_failures", 0), full.get("raw_parse_failures", 0)]
    text = (
        f"tiny policy: hybrid {hybrid['agreement']:.1%}, full {full['agreement']:.1%}; raw parse "
        f"failures {failures[0]:.1%} / {failures[1]:.1%}"
    )
    gaps = [hybrid["agreement"] - full["agreement"]]
    tiny_holds = gaps[0] >= claim["min_gap"] or failures[1] > failures[0]
    real_gaps = []
    pairs = [("bnb-hybrid", "bnb-nf4"), ("gguf", "gguf-full")]
    if real is not None:
        rows = {row["backend"]: row for row in real["rows"]}
        text += "; real SmolLM2 weights: " + "; ".join(
            f"{h} {rows[h]['agreement']:.1%} / {f} {rows[f]['agreement']:.1%} next-token "
            f"agreement, perplexity {rows[h]['perplexity']:.2f} / {rows[f]['perplexity']:.2f} "
            f"(fp32 {rows['torch']['perplexity']:.2f})"
            for h, f in pairs
        )
        real_gaps = [rows[h]["agreement"] - rows[f]["agreement"] for h, f in pairs]
    if actions:
        text += "; the SmolLM2 policy's actions in closed loop: " + ", ".join(
            f"{h} {actions[h]['agreement']:.1%} / {f} {actions[f]['agreement']:.1%}"
            for h, f in pairs
        )
        real_gaps += [actions[h]["agreement"] - actions[f]["agreement"] for h, f in pairs]
    holds = tiny_holds and all(gap >= claim["min_gap"] for gap in real_gaps)
    return Claim("nf4-unstable", text, holds, evidence)


def bench_config(section: dict[str, Any]) -> Any:
    """One section of ``config.yaml`` as a :class:`~litevla.runtime.bench.BenchConfig`."""
    from litevla.config import from_mapping
    from litevla.runtime.bench import BenchConfig

    return from_mapping(BenchConfig(), section)


def other_cpu_path(host: str) -> Path:
    """Where a run on ``host`` (:func:`~litevla.hardware.host_id`) is kept as another CPU's."""
    return OTHER_CPUS / (re.sub(r"[^a-z0-9]+", "-", host.lower()).strip("-") + ".json")


def other_cpu_results() -> list[dict[str, Any]]:
    """The committed runs on other kinds of CPU, by file name."""
    return [json.loads(path.read_text()) for path in sorted(OTHER_CPUS.glob("*.json"))]


def run(config_path: Path, out: Path) -> dict[str, Any]:
    from litevla.recipe import RECIPES, ensure_dataset
    from litevla.runtime.bench import measure

    ensure_dataset(RECIPES["default"].dataset)  # the stability pass's frames
    config = yaml.safe_load(config_path.read_text())
    results = {name: measure(bench_config(config[name])) for name in SECTIONS}
    results["environment"] = environment(PACKAGES)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + "\n")
    return results


TEXT_PATH = {"torch-int8-openvino": "torch-int8"}
"""The real-weight row (``real_weights.json``, text only) that scores a backend run only in
part there: OpenVINO compiles only the tower, so text-only scoring runs ``torch-int8``'s
text path."""


def deployment_verdicts(
    results: dict[str, Any],
    bars: dict[str, Any],
    real: dict[str, Any] | None = None,
    closed_loop: dict[str, Any] | None = None,
) -> list[tuple[str, ...]]:
    """(bar, expected, measured, met?) for the backend recommended for this CPU and for GGUF.
    ``real`` (``real_weights.json``) adds the next-token agreement on the released weights and
    ``closed_loop`` (``closed_loop.json``) the SmolLM2 policy's actions on the frames it met;
    without either, that part of the first bar is not met."""
    latency = by_backend(results, "latency")
    stability = by_backend(results, "stability")
    backend = results["latency"]["meta"]["recommended"]["backend"]
    chosen, stable = latency[backend], stability[backend]
    rss_ratio = chosen["peak_rss_mb"] / latency["torch"]["peak_rss_mb"]
    real_rows = {row["backend"]: row for row in real["rows"]} if real else {}
    real_agreement = real_rows.get(TEXT_PATH.get(backend, backend), {}).get("agreement")
    action_agreement = smollm2_actions(closed_loop).get(backend, {}).get("agreement")
    faithful = [stable["agreement"], real_agreement, action_agreement]
    holds = (
        chosen["speedup"] >= bars["min_speedup"]
        and chosen["size_ratio"] <= bars["max_size_ratio"]
        and rss_ratio <= bars["max_peak_rss_ratio"]
        and None not in faithful
        and min(faithful) >= bars["min_agreement"]
    )
    real_text = "; ".join(f"{a:.1%}" if a is not None else "not run" for a in faithful[1:])
    torch_paths = [b for b in latency if b != "gguf"]
    fastest = min(torch_paths, key=lambda b: latency[b]["median_s"])
    gguf_vs_fastest = latency["gguf"]["median_s"] / latency[fastest]["median_s"]
    small = by_backend(results, "small_image").get(backend)
    side = results["small_image"]["meta"]["side"]
    small_holds = small is not None and small["median_s"] <= bars["small_image_max_s"]
    return [
        (
            f"`{backend}`, recommended for this CPU, is fast, small, light and faithful at once "
            "(project bar)",
            f">= {bars['min_speedup']:g}x, weights <= {bars['max_size_ratio']:.0%}, peak RSS "
            f"<= {bars['max_peak_rss_ratio']:.0%}, agreement >= {bars['min_agreement']:.0%} "
            "(tiny policy's actions; real weights' next tokens; SmolLM2 policy's actions in "
            "closed loop)",
            f"{chosen['speedup']:.2f}x, {chosen['size_ratio']:.1%}, {rss_ratio:.1%}, "
            f"{stable['agreement']:.1%}; {real_text}",
            "met" if holds else "not met",
        ),
        (
            "`gguf` is within the bar of the fastest torch path (project bar)",
            f"<= {bars['gguf_max_vs_fastest_torch']:g}x",
            f"{gguf_vs_fastest:.2f}x of `{fastest}`",
            "met" if gguf_vs_fastest <= bars["gguf_max_vs_fastest_torch"] else "not met",
        ),
        (
            f"`{backend}` answers within the bar at {side} px (project bar)",
            f"<= {bars['small_image_max_s']:g} s",
            f"{small['median_s']:.3f} s (min {small['min_s']:.3f})" if small else "not run",
            "met" if small_holds else "not met",
        ),
    ]


def plot(results: dict[str, Any], path: Path) -> None:
    rows = results["latency"]["rows"]
    names = [row["backend"] for row in rows]
    with saved_figure(path, ncols=2, figsize=(10, 3.6)) as (_, (left, right)):
        left.bar(names, [row["median_s"] for row in rows], color="tab:blue")
        left.set_ylabel("seconds per query (median)")
        left.set_title(f"SmolVLM-256M (SmolLM2), {results['latency']['meta']['side']} px")
        right.bar(names, [row["weight_mb"] for row in rows], color="tab:orange")
        right.set_ylabel("weights (MB)")
        right.set_title("Serialized weights")
        for axis in (left, right):
            axis.tick_params(axis="x", rotation=30)


def precision_lines(meta: dict[str, Any], backends: list[str]) -> list[str]:
    """Each backend's weights by part, as :data:`~litevla.runtime.config.PRECISION_BY_PART`
    states them (tests check the torch rows against the loaded modules)."""
    from litevla.runtime.config import PARTS, PRECISION_BY_PART

    tower = meta.get("mmproj_type", "f16")
    compute = meta.get("int8_compute", "bf16")  # runs before the choice computed in bf16
    lines = [
        f"Weights by part (`litevla.runtime.config.PRECISION_BY_PART`; the GGUF tower here "
        f"{tower}, the int8 rows computing in {compute}):",
        "",
        "| backend | " + " | ".join(PARTS) + " |",
        "| --- |" + " --- |" * len(PARTS),
    ]
    for backend in backends:
        parts = [
            p.replace("f16 or bf16", tower).replace("bf16 or fp32", compute)
            for p in PRECISION_BY_PART[backend]
        ]
        lines.append(f"| `{backend}` | " + " | ".join(parts) + " |")
    return lines


def _spread(row: dict[str, Any], digits: int = 2) -> str:
    """The range of a row's run medians (its one median where it ran once)."""
    medians = row.get("run_medians_s", [row["median_s"]])
    return f"{min(medians):.{digits}f}-{max(medians):.{digits}f}"


def other_cpu_lines(
    results: dict[str, Any],
    bars: dict[str, Any],
    real: dict[str, Any] | None,
    closed_loop: dict[str, Any] | None,
) -> list[str]:
    """A run on another kind of CPU (:data:`OTHER_CPUS`): every backend's row, the backend
    recommended there and the project's bars on it. The real weights' next-token agreement
    and the closed-loop actions in the first bar are ``real``'s and ``closed_loop``'s, scored
    on the hosts they name."""
    env, meta = results["environment"], results["latency"]["meta"]
    stability = by_backend(results, "stability")
    choice = meta["recommended"]
    lines = [
        f"## On {env['host']}",
        "",
        f"Run {env['date']}, {meta['threads']} threads, the same settings and versions "
        + ", ".join(f"{k} {v}" for k, v in env["versions"].items())
        + f"; torch kernels: {meta.get('torch_kernels', 'not recorded')}; llama.cpp kernels "
        f"{meta.get('llama_cpp_kernels', 'not recorded')}. Recommended here: "
        f"`{choice['backend']}` with a {choice['mmproj_type']} GGUF tower, since {choice['why']}.",
        "",
        "| backend | measured median (runs' range) | vs fp32 | weights | peak RSS "
        "| agreement with fp32 | raw parse failures |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for backend, row in by_backend(results, "latency").items():
        stable = stability.get(backend, {})
        lines.append(
            f"| `{backend}` | {row['median_s']:.2f} s ({_spread(row)}) | {row['speedup']:.2f}x "
            f"| {row['weight_mb']:.0f} MB | {row['peak_rss_mb']:.0f} MB | "
            f"{stable.get('agreement', 1.0):.1%} | {stable.get('raw_parse_failures', 0.0):.1%} |"
        )
    small = results["small_image"]
    lines += [
        "",
        f"At {small['meta']['side']} px, seconds per query, median (runs' range): "
        + ", ".join(
            f"`{row['backend']}` {row['median_s']:.3f} ({_spread(row, 3)})" for row in small["rows"]
        )
        + ".",
        "",
        f"The project's bars on this CPU{scored_on(real, closed_loop)}:",
        "",
        "| bar | expected | measured here | verdict |",
        "| --- | --- | --- | --- |",
        *(
            f"| {c} | {e} | {m} | {v} |"
            for c, e, m, v in deployment_verdicts(results, bars, real, closed_loop)
        ),
        "",
    ]
    return lines


def scored_on(real: dict[str, Any] | None, closed_loop: dict[str, Any] | None) -> str:
    """Where the bars' agreement on real weights was scored, which need not be the host of
    the timings beside it (kernels differ between CPUs, so agreement can move a little)."""
    where = []
    if real:
        where.append(f"next tokens on {real['environment']['host']}")
    entry = (closed_loop or {}).get("policies", {}).get("smollm2")
    if entry:
        where.append(f"the SmolLM2 policy's actions on {entry['environment']['host']}")
    return f" ({', '.join(where)})" if where else ""


def closed_loop_lines(closed_loop: dict[str, Any]) -> list[str]:
    """Agreement on the frames each policy met in closed loop
    (:mod:`experiments.table1.closed_loop`), one paragraph per policy."""
    lines = []
    for result in closed_loop["policies"].values():
        rows = [r for r in result["rows"] if r["backend"] != "torch"]
        lines += [
            "",
            f"On the frames the robot sees: {result['what']} drove the benchmark's `test` "
            f"episodes ({result['episodes_label']}) under torch fp32 and "
            f"`{result['execution']}`, reaching the target in {result['successes']} of "
            f"{result['episodes']}, and each backend answered {result['frames_scored']} of the "
            f"{result['frames_seen']} frames it queried, spread evenly "
            f"({result['environment']['host']}, {result['environment']['date']}). Agreement "
            "with fp32 (raw parse failures): "
            + ", ".join(
                f"`{r['backend']}` {r['agreement']:.1%} ({r['raw_parse_failures']:.1%})"
                for r in rows
            )
            + ".",
        ]
    return lines


def gguf_parts_lines(parts: dict[str, Any]) -> list[str]:
    """The GGUF variants' agreement (:mod:`experiments.table1.gguf_parts`), one table per
    policy."""
    out = []
    for name, result in parts["policies"].items():
        out += [
            "",
            f"Which part's precision costs the GGUF export (`{name}` policy,"
            f" `python -m experiments.table1.gguf_parts`): it drove {result['episodes_label']}"
            f" under torch fp32 and `{result['execution']}` ({result['successes']} of"
            f" {result['episodes']} reached), and each export answered {result['frames_scored']}"
            f" of the {result['frames_seen']} frames it queried ({result['environment']['host']},"
            f" {result['environment']['date']}). Output tensor F32 in every row.",
            "",
            "| export | decoder | tower | weights | agreement with fp32 | raw parse failures |",
            "| --- | --- | --- | --- | --- | --- |",
            *(
                f"| {r['what']} | {r['quant']} | {r['mmproj_type']} | {r['weight_mb']:.1f} MB "
                f"| {r['agreement']:.1%} | {r['raw_parse_failures']:.1%} |"
                for r in result["rows"]
            ),
        ]
    return out


def render(results: dict[str, Any], out: Path = HERE / "RESULTS.md") -> Path:
    """``out`` (``RESULTS.md``) and the figure beside it, from the reference run ``results``
    and the committed runs on other CPUs."""
    expected = yaml.safe_load((HERE / "expected.yaml").read_text())
    committed = committed_results("table1")
    real = committed.get("real_weights")
    latency = by_backend(results, "latency")
    stability = by_backend(results, "stability")
    env = results["environment"]
    meta = results["latency"]["meta"]
    lines = [
        "# Table 1, re-measured",
        "",
        f"Run {env['date']} on {env['host']}, {meta['threads']} threads; "
        + ", ".join(f"{k} {v}" for k, v in env["versions"].items())
        + ". Generated by `make reproduce-table1`; do not edit.",
        "",
        f"Latency: SmolVLM-256M, {meta['weights']}, at {meta['side']} px: {meta['runs']} runs "
        f"of {meta['repeats']} timed queries after {meta['warmup']} warm-up, each run one child "
        "process per backend, the backends interleaved; the median of the runs' medians, and "
        "their range. "
        "Stability: the shipped tiny policy on "
        f"{results['stability']['meta']['frames']} validation frames. The paper's "
        "latencies are Raspberry Pi 4 figures; this is an x86_64 machine, so compare ratios, "
        "not seconds."
        + (f" torch kernels: {meta['torch_kernels']}." if meta.get("torch_kernels") else "")
        + (
            f" `torch-int8-openvino`'s vision tower: {meta['openvino_kernels']}."
            if meta.get("openvino_kernels")
            else ""
        )
        + (
            f" `gguf`: {meta['gguf']}, llama.cpp kernels {meta['llama_cpp_kernels']}."
            if meta.get("llama_cpp_kernels")
            else ""
        ),
        "",
        "| paper row | precision | backend | paper latency | measured median (runs' range) "
        "| paper / measured | weights | peak RSS | agreement with fp32 | raw parse failures |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    extra = [b for b in latency if b not in {r["backend"] for r in expected["rows"]}]
    table_rows = [
        (r["row"], r["precision"], r["backend"], r["latency_s"]) for r in expected["rows"]
    ]
    table_rows += [("(project)", "", backend, None) for backend in extra]
    for row, precision, backend, paper_s in table_rows:
        measured = latency[backend]
        stable = stability.get(backend, {})
        ratio = f"{paper_s / measured['median_s']:.0f}x" if paper_s else "-"
        paper = f"{paper_s:g} s" if paper_s else "-"
        lines.append(
            f"| {row} | {precision} | `{backend}` | {paper} | {measured['median_s']:.2f} s "
            f"({_spread(measured)}) | {ratio} | {measured['weight_mb']:.0f} MB | "
            f"{measured['peak_rss_mb']:.0f} MB | {stable.get('agreement', 1.0):.1%} | "
            f"{stable.get('raw_parse_failures', 0.0):.1%} |"
        )
    lines += ["", *precision_lines(meta, list(latency))]
    if closed_loop := committed.get("closed_loop"):
        lines += closed_loop_lines(closed_loop)
    if gguf_parts := committed.get("gguf_parts"):
        lines += gguf_parts_lines(gguf_parts)
    small, chosen = results["small_image"], meta["recommended"]["backend"]
    split = by_backend(results, "small_image")[chosen]
    lines += [
        "",
        f"At {small['meta']['side']} px (the same model saved for that size, same "
        "settings), seconds per query, median (runs' range): "
        + ", ".join(
            f"`{row['backend']}` {row['median_s']:.3f} ({_spread(row, 3)})" for row in small["rows"]
        )
        + f"; `{chosen}` spent {split['vision']:.3f} s in the vision tower, "
        f"{split['prefill']:.3f} s in the prompt and {split['decode']:.3f} s decoding "
        f"'{small['answers'][chosen][0]}'.",
    ]
    lines += [
        "",
        "The paper's first two rows are the same architecture: merging LoRA leaves SmolVLM-256M's "
        "shape unchanged, so `torch` fp32 measures both. The paper gives them 11 s and 18 min "
        "(a 98x gap) for one forward pass of the same network.",
        "",
        "The paper's claims (`paper/CLAIMS.md` gives each in full), then the project's bars"
        f"{scored_on(real, committed.get('closed_loop'))}:",
        "",
        "| claim | measured here | verdict |",
        "| --- | --- | --- |",
        *(f"| {c.id} | {c.measured} | {c.verdict} |" for c in claims(with_real_weights(results))),
        "",
        "| bar | expected | measured here | verdict |",
        "| --- | --- | --- | --- |",
        *(
            f"| {c} | {e} | {m} | {v} |"
            for c, e, m, v in deployment_verdicts(
                results, expected["deployment"], real, committed.get("closed_loop")
            )
        ),
        "",
        "![Table 1 latency and weights](table1.png)",
        "",
    ]
    for other in other_cpu_results():
        lines += other_cpu_lines(other, expected["deployment"], real, committed.get("closed_loop"))
    plot(results, out.with_name("table1.png"))
    out.write_text("\n".join(lines))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=HERE / "config.yaml")
    parser.add_argument("--render-only", action="store_true")
    parser.add_argument(
        "--other-cpu",
        action="store_true",
        help="keep this run as another CPU's (results/other_cpus/), not the reference run",
    )
    args = parser.parse_args()
    if not args.render_only:
        run(args.config, other_cpu_path(host_id()) if args.other_cpu else RESULTS)
    print(f"wrote {render(json.loads(RESULTS.read_text()))}")


if __name__ == "__main__":
    main()
