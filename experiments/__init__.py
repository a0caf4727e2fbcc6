"""The paper's experiments, one folder each; run one from the checkout with
``python -m experiments.<name>.run`` (``make reproduce`` runs them all)."""
