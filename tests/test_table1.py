"""Table 1's verdicts follow the tolerances in expected.yaml."""

import json
from pathlib import Path

import yaml

from experiments.table1 import run as table1

TABLE1 = Path(__file__).resolve().parents[1] / "experiments" / "table1"


def results(hybrid_s, nf4_s, hybrid_size, agreements):
    def row(backend, median, size, agreement):
        return {
            "backend": backend,
            "median_s": median,
            "speedup": 10.0 / median,
            "size_ratio": size,
            "agreement": agreement,
            "raw_parse_failures": 0.0,
            "peak_rss_mb": 900.0,
        }

    latency = [row("torch", 10.0, 1.0, 1.0), row("bnb-hybrid", hybrid_s, hybrid_size, 1.0)]
    latency.append(row("bnb-nf4", nf4_s, 0.24, 1.0))
    stability = [row("bnb-hybrid", 1, 1, agreements[0]), row("bnb-nf4", 1, 1, agreements[1])]
    meta = {"threads": 2}
    return {
        "latency": {"rows": latency, "meta": meta},
        "stability": {"rows": stability},
        "environment": {"host": "a CPU (avx2; 2 cores)", "date": "today"},
    }


PAPER_SHAPED = ("hybrid-speedup", "nf4-fastest", "memory-saving", "nf4-unstable")


def verdicts(measured, real=None):
    rows = table1.claims({"results": measured} | ({"real_weights": real} if real else {}))
    return {c.id: c.verdict for c in rows if c.id in PAPER_SHAPED}


def test_the_paper_shape_is_reproduced_and_its_opposite_is_not():
    as_paper = verdicts(results(1.1, 0.9, 0.25, (0.99, 0.80)))
    assert list(as_paper.values()) == ["reproduced"] * 4
    opposite = verdicts(results(12.0, 15.0, 0.40, (0.80, 0.79)))
    assert list(opposite.values()) == ["not reproduced"] * 4


def test_a_claim_on_both_models_holds_only_where_both_show_it():
    real = {
        "rows": [
            {"backend": b, "agreement": a, "perplexity": 3.0, "size_ratio": r}
            for b, a, r in (
                ("torch", 1.0, 1.0),
                ("bnb-hybrid", 0.97, 0.36),
                ("bnb-nf4", 0.90, 0.24),
                ("gguf", 0.95, 0.37),
                ("gguf-full", 0.94, 0.20),
            )
        ]
    }
    both = verdicts(results(1.1, 0.9, 0.25, (0.99, 0.80)), real)
    assert both["nf4-unstable"] == "not reproduced", "a 1-point GGUF gap"
    real["rows"][-1]["agreement"] = 0.80
    assert verdicts(results(1.1, 0.9, 0.25, (0.99, 0.80)), real)["nf4-unstable"] == "reproduced"
    actions = [("bnb-hybrid", 0.97), ("bnb-nf4", 0.96), ("gguf", 0.95), ("gguf-full", 0.80)]
    closed_loop = {
        "policies": {"smollm2": {"rows": [{"backend": b, "agreement": a} for b, a in actions]}}
    }
    measured = {"results": results(1.1, 0.9, 0.25, (0.99, 0.80)), "real_weights": real}
    rows = table1.claims(measured | {"closed_loop": closed_loop})
    verdict = {c.id: c.verdict for c in rows}["nf4-unstable"]
    assert verdict == "not reproduced", "a 1-point bnb gap on the SmolLM2 policy's actions"


def test_results_md_regenerates_unchanged_from_the_committed_runs(tmp_path):
    reference = json.loads(table1.RESULTS.read_text())
    out = table1.render(reference, tmp_path / "RESULTS.md")
    assert out.read_text() == (TABLE1 / "RESULTS.md").read_text()
    for other in table1.other_cpu_results():
        assert f"## On {other['environment']['host']}" in out.read_text()


def test_a_run_on_another_cpu_is_kept_under_its_host_id():
    path = table1.other_cpu_path("AMD EPYC (avx2 avx512f avx512_bf16; 2 cores)")
    assert path == table1.OTHER_CPUS / "amd-epyc-avx2-avx512f-avx512-bf16-2-cores.json"


def test_table1_names_every_claim_it_bears_on_even_before_it_ran():
    missing = table1.claims({})
    assert [c.id for c in missing] == list(table1.CLAIM_IDS)
    assert {c.verdict for c in missing} == {"not run yet"}


def test_the_deployment_bars_judge_the_backend_recommended_for_the_cpu():
    bars = yaml.safe_load((TABLE1 / "expected.yaml").read_text())["deployment"]

    def run(speedup, size, agreement, gguf_s, small_s=0.15, rss=300.0, real=0.99, actions=0.99):
        recommended = {"backend": "gguf", "why": "no bf16"}
        latency = [
            {"backend": "torch", "median_s": 2.0, "peak_rss_mb": 1000.0},
            {"backend": "torch-int8", "median_s": 1.0, "peak_rss_mb": 500.0},
            {"backend": "gguf", "speedup": speedup, "size_ratio": size, "median_s": gguf_s}
            | {"peak_rss_mb": rss},
        ]
        stability = [{"backend": "gguf", "agreement": agreement}]
        small = [{"backend": "gguf", "median_s": small_s, "min_s": small_s}]
        text_rows = {"rows": [{"backend": "gguf", "agreement": real}]}
        closed_loop = {
            "policies": {"smollm2": {"rows": [{"backend": "gguf", "agreement": actions}]}}
        }
        verdicts = table1.deployment_verdicts(
            {
                "latency": {"rows": latency, "meta": {"recommended": recommended}},
                "stability": {"rows": stability},
                "small_image": {"rows": small, "meta": {"side": 256}},
            },
            bars,
            text_rows if real is not None else None,
            closed_loop if actions is not None else None,
        )
        return [v[-1] for v in verdicts]

    assert run(2.5, 0.24, 0.99, 1.1) == ["met", "met", "met"]
    assert run(2.5, 0.24, 0.99, 1.1, small_s=0.2) == ["met", "met", "met"], "at the bar"
    assert run(2.5, 0.24, 0.99, 1.1, small_s=0.21) == ["met", "met", "not met"]
    assert run(2.5, 0.26, 0.99, 1.3, small_s=0.21) == ["not met", "not met", "not met"]
    assert run(1.9, 0.24, 0.99, 1.1)[0] == "not met"
    assert run(2.5, 0.24, 0.97, 1.1)[0] == "not met"
    assert run(2.5, 0.24, 0.99, 1.1, rss=450.0)[0] == "not met", "peak RSS 45% of fp32's"
    assert run(2.5, 0.24, 0.99, 1.1, real=0.95)[0] == "not met", "real weights' next tokens"
    assert run(2.5, 0.24, 0.99, 1.1, real=None)[0] == "not met", "real weights not scored"
    assert run(2.5, 0.24, 0.99, 1.1, actions=0.97)[0] == "not met", "the SmolLM2 policy's actions"
    assert run(2.5, 0.24, 0.99, 1.1, actions=None)[0] == "not met", "the policy not driven"


def test_verify_holds_a_stability_row_only_within_tolerance(tmp_path, monkeypatch, capsys):
    import json

    import pytest

    from experiments.table1 import verify

    def section(agreement, failures):
        rows = [{"backend": "torch", "agreement": 1.0, "raw_parse_failures": 0.0}]
        rows.append({"backend": "gguf", "agreement": agreement, "raw_parse_failures": failures})
        return {"stability": {"rows": rows}}

    committed = tmp_path / "results.json"
    committed.write_text(json.dumps(section(0.99, 0.0)))
    monkeypatch.setattr(verify, "RESULTS", committed)
    monkeypatch.setattr("litevla.recipe.ensure_dataset", lambda recipe: None)
    measured = {"now": section(0.98, 0.01)}  # measure() returns the one section it ran
    monkeypatch.setattr(
        "litevla.runtime.bench.measure", lambda config: measured["now"]["stability"]
    )
    with pytest.raises(SystemExit) as exit_info:
        verify.main()
    assert (
        exit_info.value.code == 0
        and "gguf: agreement 98.0% against 99.0%" in capsys.readouterr().out
    )
    measured["now"] = section(0.95, 0.0)
    with pytest.raises(SystemExit) as exit_info:
        verify.main()
    assert exit_info.value.code == 1 and "DOES NOT HOLD" in capsys.readouterr().out
