"""The committed benchmark results: they regenerate RESULTS.md and the README's table unchanged,
and the baselines on ``test`` keep the bars that make the benchmark one a policy can fail."""

import gzip
import json

from experiments.benchmark.run import (
    HERE,
    README,
    README_BEGIN,
    README_END,
    RESULTS_DIR,
    backend_section,
    readme_block,
    render,
)
from litevla.sim.suite import FAMILIES


def test_results_md_and_the_readme_table_regenerate_unchanged(tmp_path):
    assert render(out=tmp_path / "RESULTS.md").read_text() == (HERE / "RESULTS.md").read_text()
    assert f"{README_BEGIN}\n{readme_block()}\n{README_END}" in README.read_text()


def test_a_backend_is_compared_with_torch_episode_by_episode(tmp_path):
    def write(name: str, successes: list[bool]) -> None:
        (tmp_path / f"{name}.json").write_text("{}")
        rows = [
            {"id": f"e{i}", "success": s, "driver": "policy", "swapped_from": None}
            for i, s in enumerate(successes)
        ]
        rows.append({"id": "e0", "success": False, "driver": "policy", "swapped_from": "red"})
        with gzip.open(tmp_path / f"{name}.episodes.jsonl.gz", "wt") as file:
            file.writelines(json.dumps(row) + "\n" for row in rows)

    write("default-torch", [True] * 10 + [False] * 10)
    write("default-gguf", [True] * 8 + [False] * 12)  # 10 points below torch
    write("default-gguf-q8_0", [False] + [True] * 10 + [False] * 9)  # as many, two differ
    results = {name: {} for name in ("default-torch", "default-gguf", "default-gguf-q8_0")}
    rows = {line.split(" | ")[0]: line for line in backend_section(tmp_path, results)}
    assert rows["| default-gguf"].endswith("| -10.0 | 18/20 | missed |")
    assert rows["| default-gguf-q8_0"].endswith("| +0.0 | 18/20 | met |")


def test_on_test_no_trivial_baseline_scores_and_the_operator_does():
    baselines = json.loads((RESULTS_DIR / "baselines.json").read_text())
    assert baselines["split"] == "test"
    drivers = baselines["drivers"]
    for family in FAMILIES:
        assert drivers["stop"]["families"][family]["success"] <= 0.05, family
        assert drivers["operator"]["families"][family]["success"] >= 0.95, family
        assert drivers["operator"]["families"][family]["starts_in_success_zone"] == 0, family
        assert drivers["operator"]["families"][family]["episodes"] >= 100, family
    assert drivers["nearest"]["families"]["choose"]["success"] <= 0.40


def test_every_reported_result_ran_the_same_episodes_and_was_logged():
    log = [json.loads(line) for line in (HERE / "test_log.jsonl").read_text().splitlines()]
    logged = {(entry["policy_sha256"], entry["commit"]) for entry in log}
    for path in RESULTS_DIR.glob("*.json"):
        result = json.loads(path.read_text())
        assert result["episodes_label"] == "test split, 100 per family", path
        assert (result["policy_sha256"], result["commit"]) in logged, path


def test_the_weights_behind_every_reported_result_are_shipped():
    from litevla.shipped import folder_sha256, read_manifest

    manifest = read_manifest(HERE.parent / "checkpoints" / "MANIFEST.json")
    shipped = {entry["sha256"] for entry in manifest.values()}
    for name, entry in manifest.items():
        assert folder_sha256(HERE.parent / "checkpoints" / name) == entry["sha256"], name
    for path in RESULTS_DIR.glob("*.json"):
        result = json.loads(path.read_text())
        if not result["policy"].startswith("baseline:"):
            assert result["policy_sha256"] in shipped, path
