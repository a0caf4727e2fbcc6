"""What an experiment says about the paper's claims, and where its committed results live.

Each experiment that bears on a claim exports ``claims(results) -> list[Claim]``, computed from
its committed ``experiments/<name>/results/*.json`` alone (:func:`committed_results`), so
``paper/CLAIMS.md`` regenerates from a fresh clone. ``paper.ledger`` joins them with
``paper/claims.yaml`` by id.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

HERE = Path(__file__).resolve().parent

Kind = Literal["measured", "config", "not testable", "not run", "inconsistent"]
VERDICTS = {
    ("measured", True): "reproduced",
    ("measured", False): "not reproduced",
    ("config", True): "config as the paper's",
    ("config", False): "config unlike the paper's",
    ("not testable", None): "not testable here",
    ("not run", None): "not run yet",
    ("inconsistent", None): "inconsistent in the paper",
}
"""Every verdict a row can carry: a measured one apart from one that compares a config."""


@dataclass(frozen=True)
class Claim:
    """One claim's row: the figure measured, whether the claim holds on it, and the evidence
    (hardware and results file). ``holds`` is None where nothing here can decide it."""

    id: str
    measured: str
    holds: bool | None
    evidence: str
    kind: Kind = "measured"
    qualifier: str = ""
    """Words after the verdict that narrow it, such as where it holds and where not."""

    def __post_init__(self) -> None:
        if (self.kind, self.holds) not in VERDICTS:
            raise ValueError(f"claim {self.id}: a {self.kind} claim cannot have holds={self.holds}")

    @property
    def verdict(self) -> str:
        text = VERDICTS[self.kind, self.holds]
        return f"{text} {self.qualifier}" if self.qualifier else text


def not_run(ids: tuple[str, ...], command: str) -> list[Claim]:
    """The rows of claims whose results are not committed, naming the command that makes them."""
    return [Claim(i, "not run", None, f"`{command}`", "not run") for i in ids]


def results_dir(name: str) -> Path:
    """Where experiment ``name`` keeps its committed results."""
    return HERE / name / "results"


def committed_results(name: str) -> dict[str, Any]:
    """Every ``results/*.json`` of experiment ``name``, by file stem (empty when none)."""
    return {p.stem: json.loads(p.read_text()) for p in sorted(results_dir(name).glob("*.json"))}
