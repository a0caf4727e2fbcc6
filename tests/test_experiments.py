"""The figure, estimate and dataset experiments compute what their READMEs say."""

import importlib
import json
from collections import Counter
from pathlib import Path

import pytest
import yaml

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


def load(name):
    return importlib.import_module(f"experiments.{name}.run")


def table1_results():
    def row(backend, median, weights, peak):
        return {"backend": backend, "median_s": median, "weight_mb": weights, "peak_rss_mb": peak}

    return {
        "latency": {
            "meta": {"gflop_per_query": 120.0, "side": 512, "peaks_gflops": {"float32": 300.0}},
            "rows": [
                row("torch", 1.0, 1000.0, 2000.0),
                row("bnb-hybrid", 1.1, 360.0, 1200.0),
                row("bnb-nf4", 1.2, 250.0, 1000.0),
                row("gguf", 2.0, 380.0, 500.0),
            ],
        },
        "environment": {"date": "today", "host": "test cpu (avx2; 2 cores)"},
    }


def test_pi4_estimate_is_compute_plus_weight_reads_per_token():
    pi4 = load("pi4_estimate")
    config = yaml.safe_load((EXPERIMENTS / "pi4_estimate" / "config.yaml").read_text())
    counts = Counter(text_model=100_000_000, lm_head=20_000_000)
    rows = {r["backend"]: r for r in pi4.estimate(config, table1_results(), counts)["rows"]}
    pi = config["pi4"]
    compute = 120.0 / pi["sustained_fp32_gflops"]
    fp32_read = config["new_tokens"] * 120_000_000 * 4.0 / (pi["sustained_read_gbs"] * 1e9)
    assert rows["torch"]["estimate_s"] == pytest.approx(compute + fp32_read)
    assert rows["bnb-nf4"]["decode_read_s"] == pytest.approx(fp32_read * 0.5625 / 4.0)
    assert rows["bnb-nf4"]["estimate_s"] < rows["bnb-hybrid"]["estimate_s"]
    assert rows["bnb-hybrid"]["estimate_s"] < rows["torch"]["estimate_s"]
    assert rows["torch"]["scaled_from_here_s"] == pytest.approx(300.0 / pi["sustained_fp32_gflops"])


def test_parameter_counts_read_the_safetensors_header_per_part(tmp_path):
    torch = pytest.importorskip("torch")
    from safetensors.torch import save_file

    save_file(
        {
            "model.text_model.layers.0.weight": torch.zeros(3, 4),
            "model.vision_model.patch.weight": torch.zeros(5),
            "lm_head.weight": torch.zeros(2, 3),
        },
        tmp_path / "model.safetensors",
    )
    counts = load("pi4_estimate").parameter_counts(tmp_path)
    assert counts == {"text_model": 12, "vision_model": 5, "lm_head": 6}


def test_figure2_savings_are_shares_of_fp32():
    figure2 = load("figure2")
    rows = {r["backend"]: r for r in table1_results()["latency"]["rows"]}
    saved = figure2.savings(rows)
    assert saved["torch"] == {"weights": 0.0, "peak_rss": 0.0}
    assert saved["bnb-nf4"]["weights"] == pytest.approx(0.75)
    assert saved["gguf"]["peak_rss"] == pytest.approx(0.75)


def test_figure2_results_md_is_what_table1s_committed_results_give(tmp_path):
    figure2 = load("figure2")
    committed = json.loads(figure2.TABLE1_RESULTS.read_text())
    out = figure2.render(committed, tmp_path / "RESULTS.md")
    assert out.read_text() == (EXPERIMENTS / "figure2" / "RESULTS.md").read_text()


def test_dataset_shares_follow_the_paper_counts():
    dataset = load("dataset")
    expected = yaml.safe_load((EXPERIMENTS / "dataset" / "expected.yaml").read_text())
    classes = ["backward", "forward", "stop", "turn_left", "turn_right"]
    shares = dataset.paper_shares(expected, classes)
    assert sum(shares.values()) == pytest.approx(1.0)
    assert shares["backward"] == pytest.approx(1152 / (1152 + 4 * 2990))


def test_figure3_lists_every_roadmap_phase(tmp_path, monkeypatch):
    figure3 = load("figure3")
    monkeypatch.setattr(figure3, "HERE", tmp_path)
    text = figure3.render().read_text()
    from roadmap import PHASES

    for phase in PHASES:
        assert f"| {phase.number} | {phase.name} | `{phase.package}` |" in text


def latency_results(cells, policy="h2", operator_times=None):
    operator = {
        "success_rate": 1.0,
        "collision_rate": 0.05,
        "mean_time_to_target_s": 4.0,
        "times_s": operator_times or {"1": 4.0, "2": 4.0},
    }
    rows = []
    for (execution, latency), (success, collision, time_s, *extra) in cells.items():
        times_s = {"1": time_s, "2": time_s, **(extra[0] if extra else {})}
        rows.append(
            {
                "policy": policy,
                "execution": execution,
                "latency_s": latency,
                "success_rate": success,
                "collision_rate": collision,
                "mean_time_to_target_s": time_s,
                "times_s": times_s,
            }
        )
    environment = {"default_execution": "replace_on_arrival"}
    return {"operator": operator, "cells": rows, "environment": environment}


def test_latency_recommends_the_execution_that_passes_most_checks_then_succeeds_most():
    latency = load("latency")
    cells = {
        ("stop_and_wait", 0): (1.0, 0.0, 4.0),
        ("stop_and_wait", 1.0): (1.0, 0.0, 9.0),  # too slow: three checks of four
        ("stop_and_wait", 5): (0.0, 0.0, None),  # past 2.5 s: not counted
        ("latency_aware", 0): (1.0, 0.0, 4.0),
        ("latency_aware", 1.0): (0.95, 0.1, 5.0),  # collides more than the operator: three
        ("latency_aware", 5): (1.0, 0.0, 20.0),
    }

    def best() -> str:
        results = latency_results(cells)
        results["cells"] += latency_results({("replace_on_arrival", 0): (1.0, 0, 4.0)}, "h0.5")[
            "cells"
        ]
        return latency.recommended(results, "h2")

    assert best() == "stop_and_wait", "equal checks: the most successes"
    cells[("latency_aware", 1.0)] = (0.9, 0.05, 5.0)  # all four checks, fewer successes
    assert best() == "latency_aware"


def test_latency_policy_names_and_descriptions_tell_chunks_from_plans():
    latency = load("latency")
    assert latency.policy_name({"chunk_horizon_s": 0.5}) == "h0.5"
    assert latency.policy_name({"chunk_horizon_s": 3.0, "plan_actions": 4}) == "h3_plan4"
    assert latency.policy_name({"chunk_horizon_s": 1.0, "lookahead_s": 1.0}) == "h1_ahead1"
    assert "labelled 1 s after" in latency.describe({"chunk_horizon_s": 1, "lookahead_s": 1})
    assert "plans of up to 4" in latency.describe({"chunk_horizon_s": 3.0, "plan_actions": 4})
    recovering = {"chunk_horizon_s": 3.0, "plan_actions": 2, "recoveries": 150}
    assert latency.policy_name(recovering) == "h3_plan2_dagger150"
    assert latency.describe(recovering).endswith(", 150 recovery episodes")
    second = {**recovering, "rounds": 2}
    assert latency.policy_name(second) == "h3_plan2_dagger150x2"
    assert latency.describe(second).endswith(", 2 rounds of 150 recovery episodes")
    again = {**second, "train_seed": 1}
    assert latency.policy_name(again) == "h3_plan2_dagger150x2_seed1"
    assert latency.describe(again).endswith("recovery episodes, fine-tuned again with seed 1")
    assert latency.first_training(again) == second


def test_latency_label_settings_are_the_librarys_recipes_or_their_rounds():
    from litevla.recipe import RECIPES

    latency = load("latency")
    plan = RECIPES["plan"]
    assert latency.recipe_for({"chunk_horizon_s": 0.5}) == RECIPES["default"]
    plain = {"chunk_horizon_s": 3.0, "plan_actions": 2}
    assert latency.recipe_for({**plain, "recoveries": 150, "rounds": 2}) == plan
    assert latency.recipe_for(plain).train.out == plan.round_run(0)
    assert latency.recipe_for({**plain, "recoveries": 150}).train.out == plan.round_run(1)
    again = latency.recipe_for({**plain, "recoveries": 150, "rounds": 2, "train_seed": 1})
    assert again.round_dataset(2) == plan.round_dataset(2), "the same data"
    assert again.train.seed == 1 and again.train.out.name == "tiny_sim_plan_seed1"
    assert again.up_to(1).train == plan.up_to(1).train, "the same rounds"
    other = latency.recipe_for({"chunk_horizon_s": 1.0})
    assert other.dataset.out.name == "sim_h1" and other.train.out.name == "tiny_sim_h1"
    with pytest.raises(ValueError, match="plan recipe's only"):
        latency.recipe_for({"chunk_horizon_s": 1.0, "recoveries": 10})


def test_latency_bars_compare_with_the_operator_without_latency():
    latency = load("latency")
    cells = {
        ("latency_aware", 0): (1.0, 0.05, 8.0),  # slow already at 0 s: time is not its own
        ("latency_aware", 1.0): (0.85, 0.05, 5.9),
        ("latency_aware", 2.5): (0.5, 0.05, 9.0),
    }

    def checks() -> list[bool]:
        return [holds for _, holds in latency.bars(latency_results(cells), "h2", "latency_aware")]

    assert checks() == [True, True, True, True]
    cells[("latency_aware", 1.0)] = (0.85, 0.1, 6.1)  # 6.1 s > 1.5 x the operator's 4.0 s
    assert checks() == [True, False, False, True]
    cells[("latency_aware", 2.5)] = (0.5, 0.1, 9.0)
    assert checks() == [True, False, False, False]


def test_latency_time_bar_compares_the_arenas_both_cells_reached():
    latency = load("latency")
    cells = {
        ("latency_aware", 0): (1.0, 0.0, 4.0),
        ("latency_aware", 1.0): (1.0, 0.0, 5.5, {"3": 30.0}),  # a long arena only it reached
        ("latency_aware", 2.5): (1.0, 0.0, 9.0),
    }
    results = latency_results(cells, operator_times={"1": 4.0, "2": 4.0, "3": None})
    assert [holds for _, holds in latency.bars(results, "h2", "latency_aware")][2]
    results["cells"][1]["times_s"]["2"] = 7.0  # (5.5 + 7.0) / 2 > 1.5 x 4.0
    assert not [holds for _, holds in latency.bars(results, "h2", "latency_aware")][2]


def test_latency_claim_rests_on_the_policy_with_most_checks_and_is_confirmed_elsewhere():
    latency = load("latency")
    holds = {
        ("latency_aware", 0): (1.0, 0.0, 4.0),
        ("latency_aware", 1.0): (0.9, 0.0, 5.0),
        ("latency_aware", 2.5): (0.9, 0.0, 9.0),
    }
    slow = {("stop_and_wait", 0): (1.0, 0.0, 4.0), ("stop_and_wait", 1.0): (1.0, 0.0, 9.0)}
    slow[("stop_and_wait", 2.5)] = (1.0, 0.0, 15.0)
    results = latency_results(holds, "h3_plan2")
    results["cells"] += latency_results(slow, "h0.5")["cells"]
    plans = {"chunk_horizon_s": 3.0, "plan_actions": 2}
    results["policies"] = {
        "h0.5": {"labels": {"chunk_horizon_s": 0.5}},
        "h3_plan2": {"labels": plans, "exact_match": 0.6},
    }
    assert latency.claim_policy(results) == ("h3_plan2", "latency_aware", [])
    # A retraining that holds as much (or more) is a test of the choice, not a candidate.
    results["policies"]["h3_plan2_seed1"] = {"labels": {**plans, "train_seed": 1}}
    results["policies"]["h3_plan2_seed1"]["exact_match"] = 0.5
    again = {**holds, ("latency_aware", 2.5): (1.0, 0.1, 9.0), ("latency_aware", 11): (1, 0, 20)}
    results["cells"] += latency_results(again, "h3_plan2_seed1")["cells"]
    assert latency.claim_policy(results) == ("h3_plan2", "latency_aware", [])
    assert latency.retrainings(results, "h3_plan2") == ["h3_plan2_seed1"]
    results["environment"]["arenas"] = "2000-2019"
    seeds = "\n".join(latency._retrainings(results))
    assert "| `h3_plan2` | 0 | 60.0% | 100% / 0% / 4.0 s | 90% / 0% / 5.0 s |" in seeds
    assert "| `h3_plan2_seed1` | 1 | 50.0% |" in seeds
    assert seeds.endswith("| missed: episodes with a collision at 2.5 s <= at 0 s |\n")
    elsewhere = latency_results({**holds, ("latency_aware", 2.5): (0.9, 0.1, 9.0)}, "h3_plan2")
    results["confirmations"] = [{**elsewhere, "arenas": "3000-3019"}]
    table = "\n".join(latency._confirmations(results))
    assert "`h3_plan2` under `latency_aware`" in table
    assert "| 3000-3019 |" in table and "missed: episodes with a collision at 2.5 s" in table
