"""The claims ledger joins every claim by id to a row computed from committed results."""

import pytest

from experiments.benchmark import run as benchmark
from experiments.claims import Claim
from paper import ledger


def test_the_committed_ledger_is_what_the_committed_results_give(capsys):
    assert ledger.main(["--check"]) == 0, capsys.readouterr().out[-3000:]


def test_check_fails_and_shows_the_difference_when_the_ledger_was_edited(
    tmp_path, monkeypatch, capsys
):
    edited = tmp_path / "CLAIMS.md"
    edited.write_text(ledger.build().replace("| split |", "| split (edited) |"))
    monkeypatch.setattr(ledger, "CLAIMS_MD", edited)
    assert ledger.main(["--check"]) == 1
    out = capsys.readouterr().out
    assert "-| split (edited) |" in out and "+| split |" in out


def test_every_claim_gets_exactly_one_row_by_id():
    paper = [{"id": "a"}, {"id": "b"}]
    row = lambda i: Claim(i, "x", True, "here")  # noqa: E731
    assert [c.id for _, c in ledger.join(paper, [row("b"), row("a")])] == ["a", "b"]
    with pytest.raises(ValueError, match="no experiment measures the claims b"):
        ledger.join(paper, [row("a")])
    with pytest.raises(ValueError, match="two rows for claim 'a'"):
        ledger.join(paper, [row("a"), row("a"), row("b")])
    with pytest.raises(ValueError, match=r"claims\.yaml lacks: c"):
        ledger.join(paper, [row("a"), row("b"), row("c")])


def test_config_verdicts_are_labelled_apart_from_measured_ones():
    rows = {c.id: c for c in ledger.config_claims()}
    assert {c.verdict for c in rows.values()} == {"config as the paper's"}
    assert Claim("x", "1.1x", False, "here").verdict == "not reproduced"
    with pytest.raises(ValueError, match="cannot have holds=None"):
        Claim("x", "1.1x", None, "here")


def _result(success, collisions, ratio, latency=0.0):
    overall = {
        "success": success,
        "successes": round(100 * success),
        "episodes": 100,
        "success_ci95": [max(0.0, success - 0.1), min(1.0, success + 0.1)],
        "collision_rate": collisions,
        "time_ratio_to_operator": ratio,
    }
    return {
        "policy": "runs/train/tiny_sim_plan/merged",
        "execution": "latency_aware",
        "latency_s": [latency],
        "suite_version": "1",
        "host": "a CPU",
        "drivers": {"policy": {"overall": overall}},
    }


def test_moving_while_reasoning_applies_every_check_at_every_latency_it_names():
    def operator(collision_rate):
        return {"drivers": {"operator": {"overall": {"collision_rate": collision_rate}}}}

    # the rows are judged beside the operator under their own executor, not stop_and_wait's
    results = {"baselines": operator(0.0), "baselines-latency_aware": operator(0.01)}
    results["plan-0s"] = _result(0.9, 0.01, 1.1)
    results["plan-1s"] = _result(0.85, 0.01, 1.3, 1.0)
    results["plan-2.5s"] = _result(0.82, 0.01, 1.4, 2.5)
    (row,) = benchmark.claims(results)
    assert row.verdict == "not run yet" and "not run at 11 s" in row.measured
    results["plan-11s"] = _result(0.81, 0.01, 1.6, 11.0)
    (row,) = benchmark.claims(results)
    assert row.verdict == "not reproduced", "time 1.6x the operator's at 11 s"
    assert "11 s (`latency_aware`): success" in row.measured
    assert "1.60x the operator's <= 1.5x NO" in row.measured
    results["plan-11s"] = _result(0.81, 0.01, 1.45, 11.0)
    assert benchmark.claims(results)[0].verdict == "reproduced"
    results["plan-2.5s"] = _result(0.82, 0.02, 1.4, 2.5)
    assert benchmark.claims(results)[0].verdict == "not reproduced", "collides more at 2.5 s"
    del results["plan-11s"]
    assert benchmark.claims(results)[0].verdict == "not reproduced", "a check failed where run"
    assert benchmark.claims({"baselines": {}})[0].verdict == "not run yet"
    del results["baselines-latency_aware"]
    assert benchmark.claims(results)[0].verdict == "not run yet", "no baselines of its executor"
