"""The claims ledger reads measured values from runs and says when a run is missing."""

import importlib.util
from pathlib import Path

LEDGER = Path(__file__).resolve().parents[1] / "paper" / "ledger.py"
spec = importlib.util.spec_from_file_location("ledger", LEDGER)
ledger = importlib.util.module_from_spec(spec)
spec.loader.exec_module(ledger)


def test_every_claim_gets_a_row_and_missing_runs_are_named(tmp_path, monkeypatch):
    monkeypatch.setattr(ledger, "TABLE1_RESULTS", tmp_path / "absent.json")
    text = ledger.build(tmp_path / "CLAIMS.md").read_text()
    rows = {line.split(" | ")[0].strip("| "): line for line in text.splitlines()[6:]}
    assert "not run yet" in rows["hybrid-speedup"]
    assert "| reproduced |" in rows["lora"] and "| reproduced |" in rows["split"]
    assert "not testable here" in rows["baseline-rate"]
    claims = ledger.yaml.safe_load((LEDGER.parent / "claims.yaml").read_text())
    assert set(rows) == {claim["id"] for claim in claims}
