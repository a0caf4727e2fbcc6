"""The benchmark harness: baselines through the same loop, metrics with counts and intervals,
one clear line for a bad request, and a log line for every look at the test split."""

import json

import pytest

from litevla.cli import main
from litevla.sim.benchmark import (
    BenchmarkConfig,
    PolicySpecError,
    check_policy_spec,
    family_metrics,
    policy_sha256,
    read_rows,
    run_suite,
    summarize,
    wilson_ci95,
)
from litevla.sim.suite import COLOURS, FAMILIES, SuiteConfig, family_seeds, make_episode
from litevla.sim.world import SimConfig

SMALL = SuiteConfig(sim=SimConfig(image_height=64, image_width=64, target_colours=COLOURS))
CONFIG = BenchmarkConfig(suite=SMALL, time_limit_s=60.0)


def test_the_wilson_interval_of_20_of_20_reaches_down_to_83_percent():
    low, high = wilson_ci95(20, 20)
    assert low == pytest.approx(0.839, abs=1e-3) and high == 1.0
    assert wilson_ci95(0, 100) == (0.0, pytest.approx(0.037, abs=1e-3))
    low, high = wilson_ci95(50, 100)
    assert low == pytest.approx(1 - high, abs=1e-4)


def row(id_: str, success: bool, path_m: float, time_s: float | None, **more) -> dict:
    return {
        "id": id_,
        "success": success,
        "path_m": path_m,
        "time_to_target_s": time_s,
        "collided": False,
        "outcome": "success" if success else "timeout",
        "starts_in_success_zone": False,
        **more,
    }


def test_spl_weights_each_success_by_the_operators_path_over_the_longer_of_the_two():
    reference = {"a": row("a", True, 2.0, 10.0), "b": row("b", True, 3.0, 12.0)}
    rows = [row("a", True, 4.0, 20.0), row("b", False, 1.0, None)]
    metrics = family_metrics(rows, reference)
    assert metrics["spl"] == pytest.approx((2.0 / 4.0 + 0.0) / 2)
    assert metrics["time_ratio_to_operator"] == pytest.approx(2.0)  # only "a" both reached
    assert metrics["time_ratio_episodes"] == 1
    assert (metrics["successes"], metrics["episodes"], metrics["timeouts"]) == (1, 2, 1)


def test_a_shorter_path_than_the_operators_scores_no_more_than_one():
    metrics = family_metrics([row("a", True, 1.0, 5.0)], {"a": row("a", True, 2.0, 10.0)})
    assert metrics["spl"] == 1.0


@pytest.fixture(scope="module")
def one_per_family() -> list:
    return [make_episode(family, family_seeds("dev", family).start, SMALL) for family in FAMILIES]


@pytest.fixture(scope="module")
def baseline_rows(one_per_family) -> list[dict]:
    return run_suite("baseline:operator", one_per_family, CONFIG, progress=False)


def test_every_baseline_drives_every_episode_and_only_the_operator_reaches_them_all(
    baseline_rows,
):
    drivers = summarize(baseline_rows)
    assert set(drivers) == {"stop", "nearest", "operator"}
    for family in FAMILIES:
        assert drivers["operator"]["families"][family]["successes"] == 1, family
        assert drivers["stop"]["families"][family]["successes"] == 0, family
        assert drivers["operator"]["families"][family]["spl"] == 1.0
    assert drivers["nearest"]["families"]["search"]["successes"] == 0  # the target is unseen
    assert not any(r["starts_in_success_zone"] for r in baseline_rows)
    stops = [r for r in baseline_rows if r["driver"] == "stop"]
    assert {r["outcome"] for r in stops} == {"stalled"}


def test_the_swap_control_runs_choose_under_every_colour_and_catches_a_colour_blind_driver(
    one_per_family,
):
    choose = [e for e in one_per_family if e.family == "choose"]
    rows = run_suite("baseline:nearest", choose, CONFIG, latency_s=(0.5,), progress=False)
    swap = summarize(rows)["policy"]["families"]["choose"]["swap"]
    assert swap["runs"] == len(COLOURS)
    assert swap["reached_any"] == len(COLOURS)  # it drives to the same cylinder every time
    assert swap["reached_named"] == 1 and swap["consistency"] == 0.25


def test_a_policy_that_is_not_a_folder_or_baseline_is_refused_by_name(tmp_path):
    with pytest.raises(PolicySpecError, match="no baseline 'random'"):
        check_policy_spec("baseline:random")
    with pytest.raises(PolicySpecError, match=f"{tmp_path} is not a policy"):
        check_policy_spec(str(tmp_path))


def test_a_policy_hash_changes_with_one_byte(tmp_path):
    (tmp_path / "config.json").write_text("{}")
    (tmp_path / "model.safetensors").write_bytes(b"\0" * 64)
    before = policy_sha256(str(tmp_path))
    (tmp_path / "model.safetensors").write_bytes(b"\0" * 63 + b"\1")
    assert policy_sha256(str(tmp_path)) != before


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--split", "train"], "no split 'train'"),
        (["--family", "dance", "--first-seed", "1"], "no family 'dance'"),
        (["--split", "dev", "--execution", "sprint"], "no execution 'sprint'"),
        ([], "give --split dev|test"),
        (["--split", "dev", "--ros"], "--ros drives a policy folder"),
    ],
)
def test_a_bad_request_is_one_line_and_exit_2(capsys, argv, message):
    with pytest.raises(SystemExit) as exit_:
        main(["eval", "suite", "--policy", "baseline:stop", *argv])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and "Traceback" not in err


@pytest.mark.parametrize("extra", [["--workers", "2"], ["--latency-s", "0.5"]])
def test_ros_episodes_run_in_real_time_one_at_a_time(capsys, extra):
    argv = ["eval", "suite", "--policy", "default-gguf", "--split", "dev", "--ros", *extra]
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    assert "--ros runs in real time" in capsys.readouterr().err


def test_a_folder_that_is_not_a_policy_is_one_line_and_exit_2(capsys, tmp_path):
    with pytest.raises(SystemExit) as exit_:
        main(["eval", "suite", "--policy", str(tmp_path), "--split", "dev"])
    assert exit_.value.code == 2
    assert "is not a policy" in capsys.readouterr().err


def test_a_run_on_test_seeds_writes_results_and_appends_to_the_test_log(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    seed = family_seeds("test", "search").start
    out = tmp_path / "out" / "results.json"
    argv = ["eval", "suite", "--policy", "baseline:stop", "--family", "search"]
    argv += ["--first-seed", str(seed), "--episodes", "1", "--json", str(out)]
    argv += ["--set", "suite.sim.image_height=64", "--set", "suite.sim.image_width=64"]
    main(argv)
    main(argv)
    results = json.loads(out.read_text())
    search = results["families"]["search"]
    for key in ("episodes", "success", "success_ci95", "spl", "collision_rate"):
        assert key in search
    assert search["starts_in_success_zone"] == 0 and search["success"] == 0.0
    assert results["suite_version"] and results["policy_sha256"] and results["host"]
    assert out.with_suffix(".md").read_text().count("| search |") == 3
    assert len(read_rows(out)) == 3
    log = (tmp_path / "experiments/benchmark/test_log.jsonl").read_text().splitlines()
    assert len(log) == 2 and json.loads(log[0])["policy"] == "baseline:stop"


def test_a_run_on_dev_seeds_is_not_logged(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    seed = family_seeds("dev", "reach").start
    argv = ["eval", "suite", "--policy", "baseline:stop", "--family", "reach", "--first-seed"]
    argv += [str(seed), "--episodes", "1", "--json", str(tmp_path / "r.json")]
    main([*argv, "--set", "suite.sim.image_height=64", "--set", "suite.sim.image_width=64"])
    assert not (tmp_path / "experiments").exists()
