"""The claims ledger reads measured values from runs and says when a run is missing."""

from paper import ledger


def _rows(tmp_path):
    text = ledger.build(tmp_path / "CLAIMS.md").read_text()
    return {line.split(" | ")[0].strip("| "): line for line in text.splitlines()[6:]}


def test_every_claim_gets_a_row_and_missing_runs_are_named(tmp_path, monkeypatch):
    monkeypatch.setattr(ledger, "TABLE1_RESULTS", tmp_path / "absent.json")
    monkeypatch.setattr(ledger, "PI4_RESULTS", tmp_path / "absent_pi4.json")
    rows = _rows(tmp_path)
    assert "not run yet" in rows["hybrid-speedup"]
    assert "not run yet" in rows["baseline-rate"]
    assert "| reproduced |" in rows["lora"] and "| reproduced |" in rows["split"]
    claims = ledger.yaml.safe_load((ledger.HERE / "claims.yaml").read_text())
    assert set(rows) == {claim["id"] for claim in claims}


def test_a_pi_estimate_is_labelled_an_estimate_and_not_a_reproduction(tmp_path, monkeypatch):
    estimate = tmp_path / "pi4.json"
    estimate.write_text('{"rows": [{"backend": "torch", "estimate_s": 18.4}]}')
    monkeypatch.setattr(ledger, "PI4_RESULTS", estimate)
    row = _rows(tmp_path)["baseline-rate"]
    assert "ESTIMATE 18.4 s" in row
    assert "not testable here" in row and "| reproduced |" not in row


def test_the_legend_names_every_verdict(tmp_path):
    legend = next(
        line
        for line in ledger.build(tmp_path / "CLAIMS.md").read_text().splitlines()
        if "Verdicts:" in line
    )
    verdicts = legend.split("Verdicts: ")[1].rstrip(".").split(", ")
    assert verdicts == [
        "reproduced",
        "not reproduced",
        "not testable here",
        "not run yet",
        "inconsistent in the paper",
    ]


def test_real_weight_figures_are_read_from_their_run_and_judged_on_their_own(tmp_path, monkeypatch):
    claims = ledger.yaml.safe_load((ledger.ROOT / "experiments/table1/expected.yaml").read_text())
    monkeypatch.setattr(ledger, "TABLE1_REAL_RESULTS", tmp_path / "absent.json")
    assert ledger.real_weights("nf4_unstable", claims["claims"]["nf4_unstable"])[1] == "not run yet"
    rows = [
        ("torch", 1.0, 3.0, 1.0),
        ("bnb-hybrid", 0.97, 3.1, 0.36),
        ("bnb-nf4", 0.90, 3.6, 0.24),
        ("gguf-q4_0-hybrid", 0.95, 3.2, 0.37),
        ("gguf-q4_0-full", 0.94, 3.3, 0.20),
    ]
    fields = ("backend", "agreement", "perplexity", "size_ratio")
    results = tmp_path / "real.json"
    results.write_text(
        ledger.json.dumps({"rows": [dict(zip(fields, r, strict=True)) for r in rows]})
    )
    monkeypatch.setattr(ledger, "TABLE1_REAL_RESULTS", results)
    text, verdict = ledger.real_weights("nf4_unstable", claims["claims"]["nf4_unstable"])
    assert "bnb-hybrid 97.0% / bnb-nf4 90.0%" in text and "(fp32 3.00)" in text
    assert verdict == "reproduced", "a 7-point bnb gap clears the 5-point bar"
    text, verdict = ledger.real_weights(
        "hybrid_memory_saving", claims["claims"]["hybrid_memory_saving"]
    )
    assert text == "hybrid 64% (full NF4 76%)" and verdict == "not reproduced"


def test_the_smollm2_policys_actions_join_the_real_weight_stability_row(tmp_path, monkeypatch):
    claims = ledger.yaml.safe_load((ledger.ROOT / "experiments/table1/expected.yaml").read_text())
    text_rows = [
        {"backend": name, "agreement": 0.9, "perplexity": 3.0, "size_ratio": 0.3}
        for name in ("torch", "bnb-hybrid", "bnb-nf4", "gguf-q4_0-hybrid", "gguf-q4_0-full")
    ]
    actions = {"bnb-hybrid": 0.99, "bnb-nf4": 0.80, "gguf-q4_0-hybrid": 0.98}
    policy_rows = [{"backend": n, "agreement": a} for n, a in actions.items()]
    policy_rows.append({"backend": "gguf-q4_0-full", "agreement": 0.97})
    results = tmp_path / "real.json"
    results.write_text(ledger.json.dumps({"rows": text_rows, "policy": {"rows": policy_rows}}))
    monkeypatch.setattr(ledger, "TABLE1_REAL_RESULTS", results)
    text, verdict = ledger.real_weights("nf4_unstable", claims["claims"]["nf4_unstable"])
    assert "the SmolLM2 policy's actions: bnb-hybrid 99.0% / bnb-nf4 80.0%" in text
    assert verdict == "reproduced", "no gap in the text, a 19-point gap in the actions"


def test_the_latency_verdict_names_the_checks_missed_in_the_other_arenas(tmp_path, monkeypatch):
    def cell(policy, execution, latency_s, collision_rate, time_s):
        times = {"1": time_s, "2": time_s}
        return {
            "policy": policy,
            "execution": execution,
            "latency_s": latency_s,
            "success_rate": 1.0,
            "collision_rate": collision_rate,
            "mean_time_to_target_s": time_s,
            "times_s": times,
        }

    operator = cell("operator", "replace_on_arrival", 0, 0.0, 4.0)
    plans = [cell("h3_plan2", "latency_aware", x, 0.0, 5.0) for x in (0, 1.0, 2.5, 11)]
    again = [cell("h3_plan2_seed1", "latency_aware", x, 0.0, 7.0) for x in (0, 1.0, 2.5)]
    chunks = [cell("h0.5", "stop_and_wait", x, 0.0, 12.0) for x in (0, 1.0, 2.5, 11)]
    elsewhere = [cell("h3_plan2", "latency_aware", x, 0.05 * (x > 2), 5.0) for x in (0, 1.0, 2.5)]
    results = {
        "operator": operator,
        "policies": {
            "h0.5": {"labels": {"chunk_horizon_s": 0.5}},
            "h3_plan2": {"labels": {"chunk_horizon_s": 3.0, "plan_actions": 2}},
            "h3_plan2_seed1": {
                "labels": {"chunk_horizon_s": 3.0, "plan_actions": 2, "train_seed": 1}
            },
        },
        "cells": plans + chunks + again,
        "environment": {"default_execution": "stop_and_wait", "arenas": "2000-2019"},
        "confirmations": [{"arenas": "3000-3019", "operator": operator, "cells": elsewhere}],
    }
    path = tmp_path / "latency.json"
    path.write_text(ledger.json.dumps(results))
    monkeypatch.setattr(ledger, "LATENCY_RESULTS", path)
    text, verdict, origin = ledger.latency("default")
    assert text.startswith("default policy: 0 s: 100% success in 12.0 s")
    assert verdict.startswith("reproduced at 1-2.5 s; reproduced at 11 s")
    assert "arenas 3000-3019: missed episodes with a collision at 2.5 s <= at 0 s" in verdict
    assert "; fine-tuned again with seed 1: missed time to target at 1 s <= 1.5x" in verdict
    assert "plans of up to 2 actions" in origin and "`latency_aware`" in origin
