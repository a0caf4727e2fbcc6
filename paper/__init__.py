"""The paper's claims and their ledger: ``python -m paper.ledger`` writes ``CLAIMS.md``."""
