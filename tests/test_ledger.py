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
